#pragma once
// The scan folder's layout: where each file of a scan lives, as a path relative to the scan
// folder (docs/FORMATS.md, "The scan folder's files", has the table). The stages, the simulator
// and the tests name a scan's files only through these constants and functions, so the layout
// is written in one place.
//
//   scan.Path(layout::kCalibratedRig)              // SCAN/calib/rig.json
//   scan.Path(layout::HdrImage("cam0", 3, 1, 2))   // SCAN/hdr/cam0/s003_a01_l02.exr
//
// `cam` is the rig's camera id; `step` the table step, `arm` the lamp arm's position and `lamp`
// the lamp on the arm (lamp direction d = arm · L + lamp for L lamps per position). Numbers are
// zero-padded: steps to 3 digits, arm positions and lamps to 2, views to 6. A folder stands for
// every file below it, as in a stage record's inputs and outputs.
//
// A captured image is named by its stem (the path without extension): its EXR is Exr(stem), the
// flags of pixels without a usable exposure FlagsPng(stem), a kept raw exposure RawFrame(stem, k).

#include <string>

#include "core/shard.h"

namespace srf::layout {

// The scan's own files.
inline constexpr char kManifest[] = "scan.json";         // stage records (scan/scan_folder.h)
inline constexpr char kLock[] = ".lock";                 // ScanLock's file
inline constexpr char kDigestCache[] = ".digests.json";  // file digests by stat (digest_cache.h)
inline constexpr char kListings[] = "listings";      // each stage's output files (scan_folder.h)
std::string Listing(const std::string& stage);       // listings/<stage>.sha256
inline constexpr char kRig[] = "rig.yaml";           // the rig file of the capture
inline constexpr char kJournal[] = "journal.jsonl";  // the capture's journal

// The capture (srf acquire).
inline constexpr char kResponses[] = "response";
inline constexpr char kBackgrounds[] = "background";
inline constexpr char kTargets[] = "targets";
inline constexpr char kTargetImages[] = "targets/target";
inline constexpr char kSphereImages[] = "targets/sphere";
inline constexpr char kHdr[] = "hdr";
inline constexpr char kRaw[] = "raw";
std::string Response(const std::string& cam);                       // response/<cam>.json
std::string BackgroundStem(const std::string& cam, int step);       // background/<cam>/sSSS
std::string BacklitStem(const std::string& cam, int step);          // background/<cam>/sSSS_backlit
std::string TargetStem(const std::string& cam, int step);           // targets/target/<cam>/sSSS
std::string SphereStem(const std::string& cam, int arm, int lamp);  // targets/sphere/<cam>/aAA_lLL
std::string HdrStem(const std::string& cam, int step, int arm, int lamp);  // hdr/<cam>/sSSS_aAA_lLL
std::string ObjectBacklitStem(const std::string& cam, int step);           // hdr/<cam>/sSSS_backlit
std::string Exr(const std::string& stem);                                  // <stem>.exr
std::string FlagsPng(const std::string& stem);                             // <stem>.flags.png
std::string RawFrame(const std::string& stem, int exposure);  // raw/<stem>_eK.png (+ .json)
// The EXR of each stem above.
std::string BackgroundImage(const std::string& cam, int step);
std::string TargetImage(const std::string& cam, int step);
std::string SphereImage(const std::string& cam, int arm, int lamp);
std::string HdrImage(const std::string& cam, int step, int arm, int lamp);
std::string ObjectBacklitImage(const std::string& cam, int step);
std::string BacklitImage(const std::string& cam, int step);  // the empty table's

// The calibration (srf calibrate).
inline constexpr char kCalib[] = "calib";
inline constexpr char kCalibratedRig[] = "calib/rig.json";
inline constexpr char kCalibReport[] = "calib/report.json";
inline constexpr char kCalibResiduals[] = "calib/residuals.png";
inline constexpr char kCeresReport[] = "calib/ceres.txt";
inline constexpr char kColmapModel[] = "calib/colmap";
inline constexpr char kColmapReport[] = "calib/colmap_report.json";
inline constexpr char kColmapSfm[] = "calib/colmap_sfm";

// The build stage (srf build).
inline constexpr char kHull[] = "hull";
inline constexpr char kMasks[] = "hull/masks";
inline constexpr char kMaskSheet[] = "hull/masks.png";
inline constexpr char kHullMesh[] = "hull/hull.ply";
inline constexpr char kSurfels[] = "hull/surfels.ply";
inline constexpr char kVisibility[] = "hull/visibility";
inline constexpr char kSrf[] = "srf";
inline constexpr char kReflectance[] = "srf/reflectance.srfr";
inline constexpr char kParts[] = "srf/parts";
std::string Mask(const std::string& cam, int step);           // hull/masks/<cam>/sSSS.png
std::string VisibilityMap(const std::string& cam, int step);  // hull/visibility/<cam>/sSSS.exr
std::string ViewPartFile(int view);                           // srf/parts/vVVVVVV.srfv
std::string ShardMarkerFile(const Shard& shard);              // srf/parts/shard-I-of-N.json

// The render stage of srf run, per animation (the animation file's stem).
inline constexpr char kRender[] = "render";
std::string RenderFrames(const std::string& anim);  // render/<anim>/
std::string RenderVideo(const std::string& anim);   // render/<anim>.mp4
std::string RenderSheet(const std::string& anim);   // render/<anim>_contact_sheet.png

// Batch scripts, reports and the simulator's truth.
inline constexpr char kSlurm[] = "slurm";
inline constexpr char kReport[] = "report";
inline constexpr char kReportPage[] = "report/index.html";
inline constexpr char kTruthReport[] = "report/truth.json";
inline constexpr char kScoreReport[] = "report/score.json";  // srf sim score (pipeline/score.h)
inline constexpr char kScoreDir[] = "report/score";          // its per-frame pictures
inline constexpr char kScoreSheet[] = "report/score_errors.png";  // its error maps' sheet
inline constexpr char kTruth[] = "truth";
std::string TruthMask(const std::string& cam, int step);  // truth/masks/<cam>/sSSS.png

}  // namespace srf::layout
