#include "calibrate/pattern.h"

#include <algorithm>
#include <map>

#include <fmt/format.h>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/log.h"

namespace srf::calibrate {
namespace {

cv::Ptr<cv::aruco::Dictionary> Dictionary(const std::string& name, const std::string& where) {
  static const std::map<std::string, cv::aruco::PREDEFINED_DICTIONARY_NAME> kNames = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
      {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
      {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL}};
  auto it = kNames.find(name);
  if (it == kNames.end())
    throw InputError(where, "dictionary",
                     fmt::format("expected DICT_4X4_50, DICT_4X4_100, DICT_5X5_50, DICT_5X5_100, "
                                 "DICT_6X6_50, DICT_6X6_250 or DICT_ARUCO_ORIGINAL, got \"{}\"",
                                 name));
  return cv::aruco::getPredefinedDictionary(it->second);
}

cv::Ptr<cv::aruco::CharucoBoard> Board(const PatternSpec& s) {
  return cv::aruco::CharucoBoard::create(s.cols, s.rows, float(s.square_m), float(s.marker_m),
                                         Dictionary(s.dictionary, "pattern"));
}

}  // namespace

PatternSpec PatternSpec::Parse(const std::string& text, const std::string& where) {
  std::vector<std::string> parts;
  size_t start = 0;
  for (size_t i = 0; i <= text.size(); ++i)
    if (i == text.size() || text[i] == ':') {
      parts.push_back(text.substr(start, i - start));
      start = i + 1;
    }
  const std::string usage =
      "expected chessboard:COLSxROWS:SQUARE_M (inner corners) or "
      "charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT] (squares)";
  PatternSpec s;
  if (!ParseName(parts[0], &s.type) ||
      !((s.type == TargetType::kChessboard && parts.size() == 3) ||
        (s.type == TargetType::kCharuco && (parts.size() == 4 || parts.size() == 5))))
    throw InputError(where, "", fmt::format("{}, got \"{}\"", usage, text));
  char x = 0;
  int consumed = 0;
  if (std::sscanf(parts[1].c_str(), "%d%c%d%n", &s.cols, &x, &s.rows, &consumed) != 3 || x != 'x' ||
      consumed != int(parts[1].size()) || s.cols < 2 || s.rows < 2 || s.cols > 1000 ||
      s.rows > 1000)
    throw InputError(where, "", fmt::format("{}; bad size \"{}\"", usage, parts[1]));
  auto number = [&](const std::string& p) {
    size_t pos = 0;
    double v = 0;
    try {
      v = std::stod(p, &pos);
    } catch (const std::exception&) {
      pos = 0;
    }
    if (pos != p.size() || !(v > 0) || !std::isfinite(v))
      throw InputError(where, "", fmt::format("{}; bad length \"{}\"", usage, p));
    return v;
  };
  s.square_m = number(parts[2]);
  if (s.type == TargetType::kCharuco) {
    s.marker_m = number(parts[3]);
    if (s.marker_m >= s.square_m)
      throw InputError(where, "", "charuco: expected MARKER_M smaller than SQUARE_M");
    if (parts.size() == 5) s.dictionary = parts[4];
    Dictionary(s.dictionary, where);
  }
  return s;
}

int PatternSpec::NumCorners() const {
  return type == TargetType::kChessboard ? cols * rows : (cols - 1) * (rows - 1);
}

std::vector<cv::Point3f> TargetPoints(const PatternSpec& spec, const std::vector<int>& ids) {
  std::vector<cv::Point3f> pts;
  pts.reserve(ids.size());
  if (spec.type == TargetType::kChessboard) {
    for (int id : ids)
      pts.emplace_back(float((id % spec.cols) * spec.square_m),
                       float((id / spec.cols) * spec.square_m), 0.f);
  } else {
    const auto board = Board(spec);
    for (int id : ids) pts.push_back(board->chessboardCorners.at(size_t(id)));
  }
  return pts;
}

Detection DetectPattern(const cv::Mat& image, const PatternSpec& spec, const std::string& label) {
  Detection d;
  d.image = label;
  if (image.empty() || image.depth() != CV_8U) {
    d.reason = "not an 8-bit image";
    return d;
  }
  cv::Mat gray;
  if (image.channels() == 3)
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  else
    gray = image;
  if (spec.type == TargetType::kChessboard) {
    std::vector<cv::Point2f> corners;
    const bool found = cv::findChessboardCorners(
        gray, cv::Size(spec.cols, spec.rows), corners,
        cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK);
    if (!found) {
      d.reason = fmt::format("no complete {}x{} chessboard found", spec.cols, spec.rows);
      return d;
    }
    // The search window must stay inside the squares next to a corner: at most 40% of the
    // smallest spacing between neighbouring corners (small or oblique boards), at most 11.
    double spacing = 1e9;
    for (int r = 0; r < spec.rows; ++r)
      for (int c = 0; c < spec.cols; ++c) {
        const cv::Point2f& p = corners[r * spec.cols + c];
        if (c + 1 < spec.cols)
          spacing = std::min(spacing, double(cv::norm(corners[r * spec.cols + c + 1] - p)));
        if (r + 1 < spec.rows)
          spacing = std::min(spacing, double(cv::norm(corners[(r + 1) * spec.cols + c] - p)));
      }
    const int win = std::clamp(int(0.4 * spacing), 2, 11);
    cv::cornerSubPix(gray, corners, cv::Size(win, win), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
    d.corners = corners;
    for (int i = 0; i < int(corners.size()); ++i) d.ids.push_back(i);
  } else {
    const auto board = Board(spec);
    std::vector<std::vector<cv::Point2f>> marker_corners;
    std::vector<int> marker_ids;
    cv::aruco::detectMarkers(gray, board->dictionary, marker_corners, marker_ids);
    if (marker_ids.size() < 4) {
      d.reason = fmt::format("only {} ArUco markers found (need 4)", marker_ids.size());
      return d;
    }
    std::vector<cv::Point2f> corners;
    std::vector<int> ids;
    cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, board, corners, ids);
    if (corners.size() < 6) {
      d.reason = fmt::format("only {} ChArUco corners found (need 6)", corners.size());
      return d;
    }
    d.corners = corners;
    d.ids = ids;
  }
  d.ok = true;
  return d;
}

cv::Mat DrawCharucoBoard(const PatternSpec& spec, int pixels_per_square) {
  cv::Mat img;
  Board(spec)->draw(cv::Size(spec.cols * pixels_per_square, spec.rows * pixels_per_square), img, 0,
                    1);
  return img;
}

void LogDetections(const std::vector<Detection>& detections) {
  for (const Detection& d : detections)
    if (d.ok)
      spdlog::debug("detect: {}: {} corners", d.image, d.corners.size());
    else
      spdlog::debug("detect: {}: rejected: {}", d.image, d.reason);
}

}  // namespace srf::calibrate
