#include "calibrate/colmap.h"

#include <cmath>
#include <sstream>

#include <fmt/format.h>

#include "core/error.h"
#include "core/process.h"

namespace srf::calibrate {
namespace {

std::vector<std::string> Tokens(const std::string& line) {
  std::vector<std::string> t;
  std::istringstream in(line);
  std::string s;
  while (in >> s) t.push_back(s);
  return t;
}

struct LineReader {
  std::string file;
  int line = 0;
  InputError Error(const std::string& field, const std::string& expected) const {
    return InputError(file, field, expected, line);
  }
  double Number(const std::string& s, const std::string& field) const {
    size_t pos = 0;
    double v = 0;
    try {
      v = std::stod(s, &pos);
    } catch (const std::exception&) {
      pos = std::string::npos;
    }
    if (pos != s.size() || !std::isfinite(v))
      throw Error(field, fmt::format("expected a number, got \"{}\"", s));
    return v;
  }
  int64_t Integer(const std::string& s, const std::string& field, int64_t lo) const {
    size_t pos = 0;
    long long v = 0;
    try {
      v = std::stoll(s, &pos);
    } catch (const std::exception&) {
      pos = std::string::npos;
    }
    if (pos != s.size() || v < lo)
      throw Error(field, fmt::format("expected an integer >= {}, got \"{}\"", lo, s));
    return v;
  }
};

// Lines that are not comments or blank, with their line numbers.
std::vector<std::pair<int, std::string>> DataLines(const fs::path& path, bool keep_blank) {
  std::istringstream in(ReadFile(path));
  std::vector<std::pair<int, std::string>> out;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!line.empty() && line[0] == '#') continue;
    if (!keep_blank && Tokens(line).empty()) continue;
    out.emplace_back(n, line);
  }
  return out;
}

}  // namespace

void WriteColmapText(const ColmapModel& m, const fs::path& dir) {
  std::string cams =
      "# Camera list with one line of data per camera:\n"
      "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n";
  cams += fmt::format("# Number of cameras: {}\n", m.cameras.size());
  for (const auto& [id, c] : m.cameras) {
    cams += fmt::format("{} {} {} {}", id, c.model, c.width, c.height);
    for (double p : c.params) cams += fmt::format(" {:.17g}", p);
    cams += "\n";
  }
  std::string imgs =
      "# Image list with two lines of data per image:\n"
      "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
      "#   POINTS2D[] as (X, Y, POINT3D_ID)\n";
  imgs += fmt::format("# Number of images: {}\n", m.images.size());
  for (const auto& [id, im] : m.images) {
    const auto& q = im.cam_from_world.rotation;
    const auto& t = im.cam_from_world.translation;
    imgs += fmt::format("{} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {} {}\n", id,
                        q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z(), im.camera_id, im.name);
    std::string pts;
    for (size_t i = 0; i < im.points2d.size(); ++i)
      pts += fmt::format("{}{:.17g} {:.17g} {}", i ? " " : "", im.points2d[i].x(),
                         im.points2d[i].y(), im.point3d_ids[i]);
    imgs += pts + "\n";
  }
  std::string pts =
      "# 3D point list with one line of data per point:\n"
      "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n";
  pts += fmt::format("# Number of points: {}\n", m.points.size());
  for (const auto& [id, p] : m.points) {
    pts += fmt::format("{} {:.17g} {:.17g} {:.17g} {} {} {} {:.17g}", id, p.xyz.x(), p.xyz.y(),
                       p.xyz.z(), p.rgb[0], p.rgb[1], p.rgb[2], p.error);
    for (const auto& [img, idx] : p.track) pts += fmt::format(" {} {}", img, idx);
    pts += "\n";
  }
  WriteFileAtomic(dir / "cameras.txt", cams);
  WriteFileAtomic(dir / "images.txt", imgs);
  WriteFileAtomic(dir / "points3D.txt", pts);
}

ColmapModel ReadColmapText(const fs::path& dir) {
  ColmapModel m;
  LineReader r{(dir / "cameras.txt").string()};
  for (const auto& [n, line] : DataLines(dir / "cameras.txt", false)) {
    r.line = n;
    const auto t = Tokens(line);
    if (t.size() < 5) throw r.Error("", "expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS...");
    ColmapCamera c;
    c.id = int(r.Integer(t[0], "CAMERA_ID", 1));
    c.model = t[1];
    c.width = int(r.Integer(t[2], "WIDTH", 1));
    c.height = int(r.Integer(t[3], "HEIGHT", 1));
    for (size_t i = 4; i < t.size(); ++i) c.params.push_back(r.Number(t[i], "PARAMS"));
    // Validates the model and its parameter count.
    CameraIntrinsics::FromColmap(c.model, c.params, c.width, c.height,
                                 fmt::format("{}:{}", r.file, n));
    if (!m.cameras.emplace(c.id, c).second)
      throw r.Error("CAMERA_ID", fmt::format("duplicate id {}", c.id));
  }
  r = LineReader{(dir / "images.txt").string()};
  const auto lines = DataLines(dir / "images.txt", true);
  // Blank lines matter only as the (empty) second line of an image.
  size_t i = 0;
  while (i < lines.size()) {
    r.line = lines[i].first;
    const auto t = Tokens(lines[i].second);
    if (t.empty()) {
      ++i;
      continue;
    }
    if (t.size() < 10) throw r.Error("", "expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
    ColmapImage im;
    im.id = int(r.Integer(t[0], "IMAGE_ID", 1));
    Eigen::Quaterniond q(r.Number(t[1], "QW"), r.Number(t[2], "QX"), r.Number(t[3], "QY"),
                         r.Number(t[4], "QZ"));
    if (std::abs(q.norm() - 1) > 1e-6) throw r.Error("QW..QZ", "expected a unit quaternion");
    im.cam_from_world =
        Rigid3d(q.normalized(), {r.Number(t[5], "TX"), r.Number(t[6], "TY"), r.Number(t[7], "TZ")});
    im.camera_id = int(r.Integer(t[8], "CAMERA_ID", 1));
    if (!m.cameras.count(im.camera_id))
      throw r.Error("CAMERA_ID", fmt::format("camera {} is not in cameras.txt", im.camera_id));
    // A name may contain spaces: everything after CAMERA_ID. The set is what Tokens' operator>>
    // splits on (isspace in the C locale), so the two agree on where each field ends.
    constexpr const char* kSpace = " \t\n\v\f\r";
    const std::string& l = lines[i].second;
    size_t pos = 0;
    for (int k = 0; k < 9 && pos != std::string::npos; ++k) {
      pos = l.find_first_not_of(kSpace, pos);
      if (pos != std::string::npos) pos = l.find_first_of(kSpace, pos);
    }
    if (pos != std::string::npos) pos = l.find_first_not_of(kSpace, pos);
    if (pos == std::string::npos) throw r.Error("NAME", "expected an image name after CAMERA_ID");
    // Trailing whitespace (a CRLF file's \r) is not part of the name.
    im.name = l.substr(pos, l.find_last_not_of(kSpace) + 1 - pos);
    ++i;
    if (i < lines.size()) {
      r.line = lines[i].first;
      const auto p = Tokens(lines[i].second);
      if (p.size() % 3 != 0) throw r.Error("POINTS2D", "expected X Y POINT3D_ID triplets");
      for (size_t k = 0; k < p.size(); k += 3) {
        im.points2d.emplace_back(r.Number(p[k], "X"), r.Number(p[k + 1], "Y"));
        im.point3d_ids.push_back(r.Integer(p[k + 2], "POINT3D_ID", -1));
      }
      ++i;
    }
    if (!m.images.emplace(im.id, im).second)
      throw r.Error("IMAGE_ID", fmt::format("duplicate id {}", im.id));
  }
  r = LineReader{(dir / "points3D.txt").string()};
  for (const auto& [n, line] : DataLines(dir / "points3D.txt", false)) {
    r.line = n;
    const auto t = Tokens(line);
    if (t.size() < 8 || (t.size() - 8) % 2 != 0)
      throw r.Error("", "expected POINT3D_ID X Y Z R G B ERROR then IMAGE_ID POINT2D_IDX pairs");
    ColmapPoint p;
    p.id = r.Integer(t[0], "POINT3D_ID", 1);
    p.xyz = {r.Number(t[1], "X"), r.Number(t[2], "Y"), r.Number(t[3], "Z")};
    for (int c = 0; c < 3; ++c) {
      const int64_t v = r.Integer(t[4 + c], "RGB", 0);
      if (v > 255) throw r.Error("RGB", "expected 0..255");
      p.rgb[c] = uint8_t(v);
    }
    p.error = r.Number(t[7], "ERROR");
    for (size_t k = 8; k < t.size(); k += 2)
      p.track.emplace_back(int(r.Integer(t[k], "IMAGE_ID", 1)),
                           int(r.Integer(t[k + 1], "POINT2D_IDX", 0)));
    m.points[p.id] = p;
  }
  return m;
}

void ColmapConvert(const fs::path& input, const fs::path& output, const std::string& output_type,
                   const fs::path& log_path) {
  std::error_code ec;
  fs::create_directories(output, ec);
  const ProcessResult r =
      RunProcess({"colmap", "model_converter", "--input_path", input.string(), "--output_path",
                  output.string(), "--output_type", output_type},
                 "colmap", log_path);
  if (r.exit_code != 0)
    throw RuntimeError(fmt::format("colmap model_converter failed (exit {}); see {}", r.exit_code,
                                   log_path.string()));
}

}  // namespace srf::calibrate
