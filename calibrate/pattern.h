#pragma once
// Calibration pattern detection: chessboards (OpenCV, refined to sub-pixel) and ChArUco boards
// (OpenCV 4.6's contrib ArUco module, the pre-4.7 API). A detection that fails says why, so a
// user sees which images were rejected and for what.

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/rig.h"

namespace srf::calibrate {

struct PatternSpec {
  TargetType type = TargetType::kChessboard;
  int cols = 9;  // chessboard: inner corners across; charuco: squares across
  int rows = 6;  // chessboard: inner corners down;   charuco: squares down
  double square_m = 0.025;
  double marker_m = 0;                     // charuco: marker side
  std::string dictionary = "DICT_4X4_50";  // charuco

  // "chessboard:9x6:0.025" or "charuco:7x5:0.04:0.03:DICT_4X4_50"; InputError naming `where`.
  static PatternSpec Parse(const std::string& text, const std::string& where);
  // Number of corners a complete view of the pattern has.
  int NumCorners() const;
};

// Positions on the target (z = 0 plane, metres) of the corners with these ids: row-major inner
// corners for a chessboard, the board's own chessboardCorners for ChArUco.
std::vector<cv::Point3f> TargetPoints(const PatternSpec& spec, const std::vector<int>& ids);

struct Detection {
  std::string image;  // the file or label of the image
  bool ok = false;
  std::string reason;  // why it was rejected, when !ok
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;  // corner id of each corner (TargetPoints)
};

// One debug line per image (-v): its corners, or why it was rejected.
void LogDetections(const std::vector<Detection>& detections);

// Detects the pattern in an 8-bit gray or BGR image.
Detection DetectPattern(const cv::Mat& image, const PatternSpec& spec, const std::string& label);

// Draws a ChArUco board (for tests and for printing a target): pixels_per_square per square.
cv::Mat DrawCharucoBoard(const PatternSpec& spec, int pixels_per_square);

}  // namespace srf::calibrate
