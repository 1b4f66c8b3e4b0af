#include "bench/report.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "acquire/hdr.h"
#include "core/error.h"
#include "core/image.h"
#include "core/log.h"
#include "core/rig.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"
#include "scan/surfels_ply.h"

namespace srf::bench {

namespace {

using nlohmann::json;

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// The page under construction: sections of HTML, pictures written into img/.
class Page {
 public:
  explicit Page(fs::path dir) : dir_(std::move(dir)) {}

  void Section(const std::string& title) {
    html_ += fmt::format("<section><h2>{}</h2>\n", Escape(title));
    ++summary_.sections;
  }
  void EndSection() { html_ += "</section>\n"; }
  void Missing(const std::string& what, const std::string& command) {
    html_ += fmt::format("<p class=missing>{} not made yet: run <code>{}</code>.</p>\n",
                         Escape(what), Escape(command));
    ++summary_.missing;
  }
  void Text(const std::string& html) { html_ += html; }
  // Writes the picture as img/<name>.png and shows it.
  void Picture(const std::string& name, const cv::Mat& image, const std::string& caption) {
    const std::string rel = "img/" + name + ".png";
    WritePng(dir_ / rel, image);
    html_ +=
        fmt::format("<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>\n",
                    rel, Escape(caption), Escape(caption));
    ++summary_.pictures;
  }
  // Copies a PNG from elsewhere (re-encoded through OpenCV, so a damaged file is an error here
  // rather than a broken picture on the page).
  void CopyPicture(const std::string& name, const fs::path& png, const std::string& caption) {
    const cv::Mat image = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
    if (image.empty()) {
      Text(fmt::format("<p class=missing>{} could not be read.</p>\n", Escape(png.string())));
      return;
    }
    cv::Mat eight;
    if (image.depth() == CV_16U)
      image.convertTo(eight, CV_8U, 1.0 / 257);
    else
      eight = image;
    Picture(name, eight, caption);
  }
  void Table(const std::vector<std::string>& header,
             const std::vector<std::vector<std::string>>& rows) {
    html_ += "<table><tr>";
    for (const auto& h : header) html_ += "<th>" + Escape(h) + "</th>";
    html_ += "</tr>\n";
    for (const auto& r : rows) {
      html_ += "<tr>";
      for (const auto& c : r) html_ += "<td>" + Escape(c) + "</td>";
      html_ += "</tr>\n";
    }
    html_ += "</table>\n";
  }
  std::string html() const { return html_; }
  ReportSummary& summary() { return summary_; }

 private:
  fs::path dir_;
  std::string html_;
  ReportSummary summary_;
};

// A grid of thumbnails with a label under each.
cv::Mat ContactSheet(const std::vector<std::pair<std::string, cv::Mat>>& items, int thumb_w) {
  const int cols = std::min<int>(6, std::max<int>(1, int(items.size())));
  const int rows = (int(items.size()) + cols - 1) / cols;
  int thumb_h = thumb_w;
  if (!items.empty() && items[0].second.cols > 0)
    thumb_h = std::max(1, items[0].second.rows * thumb_w / items[0].second.cols);
  const int label_h = 18;
  cv::Mat sheet(rows * (thumb_h + label_h), cols * thumb_w, CV_8UC3, cv::Scalar(32, 32, 32));
  for (size_t i = 0; i < items.size(); ++i) {
    const int r = int(i) / cols, c = int(i) % cols;
    cv::Mat thumb, colour = items[i].second;
    if (colour.channels() == 1) cv::cvtColor(colour, colour, cv::COLOR_GRAY2BGR);
    cv::resize(colour, thumb, cv::Size(thumb_w, thumb_h), 0, 0, cv::INTER_AREA);
    thumb.copyTo(sheet(cv::Rect(c * thumb_w, r * (thumb_h + label_h), thumb_w, thumb_h)));
    cv::putText(sheet, items[i].first,
                cv::Point(c * thumb_w + 3, r * (thumb_h + label_h) + thumb_h + 13),
                cv::FONT_HERSHEY_SIMPLEX, 0.38, cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
  }
  return sheet;
}

// Up to `limit` files of `files`, evenly spread.
std::vector<std::string> Spread(const std::vector<std::string>& files, int limit) {
  if (int(files.size()) <= limit) return files;
  std::vector<std::string> out;
  for (int i = 0; i < limit; ++i) out.push_back(files[size_t(i) * files.size() / limit]);
  return out;
}

// One exposure for a whole sheet: the 99th percentile of the pictures' luminance maps to white.
double SheetExposureStops(const std::vector<Image>& images) {
  std::vector<float> lum;
  for (const Image& im : images)
    for (size_t p = 0; p < im.pixels(); p += 7) {
      float y = 0;
      for (int c = 0; c < im.channels; ++c) y += im.data[p * im.channels + c];
      lum.push_back(y / float(im.channels));
    }
  if (lum.empty()) return 0;
  const size_t k = lum.size() * 99 / 100;
  std::nth_element(lum.begin(), lum.begin() + k, lum.end());
  const double white = lum[k];
  return white > 0 ? -std::log2(white) : 0;
}

// `listed`: the folder's files (ScanFolder::ListFiles), walked once by the caller.
void ExrSheet(Page& page, const ScanFolder& scan, const std::string& folder,
              const std::vector<std::string>& listed, const std::string& name,
              const std::string& caption, const ReportOptions& o,
              const std::function<bool(const std::string&)>& keep) {
  std::vector<std::string> files;
  for (const std::string& f : listed)
    if (f.ends_with(".exr") && keep(f)) files.push_back(f);
  const size_t candidates = files.size();
  files = Spread(files, o.max_thumbnails);
  std::vector<Image> images;
  for (const std::string& f : files) images.push_back(ReadExr(scan.Path(f)));
  const double stops = SheetExposureStops(images);
  std::vector<std::pair<std::string, cv::Mat>> items;
  for (size_t i = 0; i < files.size(); ++i) {
    std::string label = files[i].substr(folder.size() + 1);
    label = label.substr(0, label.size() - 4);
    items.emplace_back(label, TonemapToSrgb8(images[i], stops));
  }
  page.Picture(
      name, ContactSheet(items, o.thumbnail_px),
      fmt::format("{} ({} of {} shown, one exposure for all)", caption, items.size(), candidates));
}

// g(z) per channel against z, one colour per camera.
cv::Mat ResponsePlot(const std::vector<std::pair<std::string, acquire::ResponseCurve>>& curves) {
  const int w = 480, h = 320, m = 40;
  cv::Mat plot(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  double lo = 1e300, hi = -1e300;
  for (const auto& [id, c] : curves)
    for (const auto& ch : c.log_inverse)
      for (int z = c.black_level + 1; z < c.saturation_level; ++z) {
        lo = std::min(lo, ch[z]);
        hi = std::max(hi, ch[z]);
      }
  if (!(hi > lo)) hi = lo + 1;
  cv::rectangle(plot, cv::Point(m, m / 2), cv::Point(w - m / 2, h - m), cv::Scalar(0, 0, 0));
  cv::putText(plot, "pixel value z", cv::Point(w / 2 - 50, h - 10), cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(plot, fmt::format("g(z) = ln E dt, {:.1f} .. {:.1f}", lo, hi),
              cv::Point(m + 4, m / 2 + 14), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  const cv::Scalar colours[] = {{200, 60, 40},  {40, 160, 40},  {40, 60, 200},
                                {160, 40, 160}, {40, 160, 160}, {160, 160, 40}};
  int k = 0;
  for (const auto& [id, c] : curves) {
    const cv::Scalar colour = colours[k++ % 6];
    for (const auto& ch : c.log_inverse) {
      std::vector<cv::Point> pts;
      for (int z = c.black_level + 1; z < c.saturation_level; ++z) {
        const double x = m + double(z) / (c.levels - 1) * (w - 1.5 * m);
        const double y = (h - m) - (ch[z] - lo) / (hi - lo) * (h - 1.5 * m);
        pts.emplace_back(int(x), int(y));
      }
      cv::polylines(plot, pts, false, colour, 1, cv::LINE_AA);
    }
    cv::putText(plot, id, cv::Point(w - m - 60, m + 14 * k), cv::FONT_HERSHEY_SIMPLEX, 0.4, colour,
                1, cv::LINE_AA);
  }
  return plot;
}

// The surfels as points from the front, the side and above, in their reference colour.
cv::Mat SurfelViews(const SurfelSet& s) {
  const int size = 320;
  cv::Mat out(size, 3 * size, CV_8UC3, cv::Scalar(24, 24, 24));
  if (s.size() == 0) return out;
  const Eigen::Vector3d lo = s.p0.rowwise().minCoeff(), hi = s.p0.rowwise().maxCoeff();
  const double extent = std::max(1e-12, (hi - lo).maxCoeff());
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const int axes[3][3] = {{0, 2, 1}, {1, 2, 0}, {0, 1, 2}};  // (right, up, depth) per view
  const char* names[3] = {"front (x, z)", "side (y, z)", "top (x, y)"};
  for (int v = 0; v < 3; ++v) {
    cv::Mat depth(size, size, CV_64F, cv::Scalar(-1e300));
    for (int64_t i = 0; i < s.size(); ++i) {
      const Eigen::Vector3d p = (s.p0.col(i) - centre) / extent;
      const int x = int((0.5 + 0.9 * p[axes[v][0]]) * (size - 1));
      const int y = int((0.5 - 0.9 * p[axes[v][1]]) * (size - 1));
      const double d = v == 2 ? p[axes[v][2]] : -p[axes[v][2]];
      if (x < 0 || y < 0 || x >= size || y >= size || d < depth.at<double>(y, x)) continue;
      depth.at<double>(y, x) = d;
      out.at<cv::Vec3b>(y, v * size + x) =
          cv::Vec3b(s.colour(2, i), s.colour(1, i), s.colour(0, i));
    }
    cv::putText(out, names[v], cv::Point(v * size + 6, 16), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
  }
  return out;
}

std::string Number(const json& v) {
  if (v.is_number_integer()) return std::to_string(v.get<int64_t>());
  if (v.is_number()) return fmt::format("{:.6g}", v.get<double>());
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

// Every number at the top level of a JSON object (and one level down), as rows.
std::vector<std::vector<std::string>> NumberRows(const json& j, const std::string& prefix = "") {
  std::vector<std::vector<std::string>> rows;
  if (!j.is_object()) return rows;
  for (const auto& [k, v] : j.items()) {
    if (v.is_number() || v.is_boolean()) rows.push_back({prefix + k, Number(v)});
    if (v.is_object() && prefix.empty())
      for (auto& r : NumberRows(v, k + ".")) rows.push_back(r);
  }
  return rows;
}

void PngsOf(Page& page, const ScanFolder& scan, const std::string& folder,
            const std::string& prefix, const std::vector<std::string>& skip = {}) {
  if (!fs::is_directory(scan.Path(folder))) return;
  std::vector<fs::path> pngs;
  for (const auto& e : fs::directory_iterator(scan.Path(folder)))
    if (e.is_regular_file() && e.path().extension() == ".png" &&
        std::find(skip.begin(), skip.end(), e.path().filename().string()) == skip.end())
      pngs.push_back(e.path());
  std::sort(pngs.begin(), pngs.end());
  for (const fs::path& p : pngs)
    page.CopyPicture(prefix + "_" + p.stem().string(), p, folder + "/" + p.filename().string());
}

const char* kStyle = R"(<style>
body { font-family: sans-serif; margin: 2em; color: #222; max-width: 1200px; }
section { margin-bottom: 2.5em; }
table { border-collapse: collapse; margin: 0.5em 0; }
td, th { border: 1px solid #ccc; padding: 2px 8px; text-align: left; font-size: 90%; }
figure { display: inline-block; margin: 0.5em; }
img { max-width: 100%; border: 1px solid #ddd; }
.missing { color: #a60; }
.met { color: #070; } .missed { color: #b00; font-weight: bold; }
</style>
)";

// Sets body attributes once every picture has loaded or failed, so a headless browser (the test)
// can read how many pictures the page shows.
const char* kCheckScript = R"(<script>
window.addEventListener('load', function () {
  var imgs = document.getElementsByTagName('img'), ok = 0;
  for (var i = 0; i < imgs.length; ++i)
    if (imgs[i].complete && imgs[i].naturalWidth > 0) ++ok;
  document.body.setAttribute('data-images-total', imgs.length);
  document.body.setAttribute('data-images-loaded', ok);
});
</script>
)";

}  // namespace

std::string ReportOptions::Check() const {
  if (max_thumbnails < 1 || max_thumbnails > 1000) return "max_thumbnails must be in 1..1000";
  if (thumbnail_px < 16 || thumbnail_px > 2048) return "thumbnail_px must be in 16..2048";
  return "";
}

namespace {

// The scan's stage records and its rig.
void ScanSection(Page& page, const fs::path& root, const ScanFolder& scan,
                 const std::string& name) {
  page.Section("Scan");
  const json& m = scan.manifest();
  page.Table({"key", "value"}, {{"folder", fs::absolute(root).lexically_normal().string()},
                                {"tool version", m.value("tool_version", "?")},
                                {"created", m.value("created_utc", "?")}});
  std::vector<std::vector<std::string>> stages;
  try {
    for (const json* s : scan.StagesInPipelineOrder())
      stages.push_back(
          {s->value("stage", "?"), s->value("status", "?"), s->value("started_utc", "?"),
           fmt::format("{:.1f}", s->value("seconds", 0.0)), std::to_string(OutputFiles(*s))});
  } catch (const json::exception& e) {
    throw InputError(scan.Path(layout::kManifest).string(), "stages",
                     fmt::format("expected stage records ({})", e.what()));
  }
  if (stages.empty())
    page.Missing("No stage record", "srf acquire RIG --out " + name);
  else
    page.Table({"stage", "status", "started (UTC)", "seconds", "output files"}, stages);
  if (fs::exists(scan.Path(layout::kRig))) {
    const Rig rig = LoadRig(scan.Path(layout::kRig));
    page.Table({"rig", "value"},
               {{"name", rig.name},
                {"cameras", std::to_string(rig.cameras.size())},
                {"table steps", std::to_string(rig.turntable.steps)},
                {"views", std::to_string(rig.NumViews())},
                {"lamp directions per view", std::to_string(rig.NumLampDirections())}});
  }
  page.EndSection();
}

// Contact sheets of the HDR images and background plates, and the recovered responses.
void CapturedViewsSection(Page& page, const ScanFolder& scan, const std::string& name,
                          const ReportOptions& o) {
  page.Section("Captured views");
  const std::vector<std::string> hdr = scan.ListFiles(layout::kHdr);
  const std::vector<std::string> plates = scan.ListFiles(layout::kBackgrounds);
  if (!hdr.empty()) {
    // One picture per view: its first lamp direction.
    std::map<std::string, bool> seen;
    ExrSheet(page, scan, layout::kHdr, hdr, "views", "Every view under its first lamp", o,
             [&](const std::string& f) {
               const std::string view = f.substr(0, f.rfind("_a"));
               return seen.emplace(view, true).second;
             });
    const std::string first = hdr.front();
    const std::string view = first.substr(0, first.rfind("_a"));
    ExrSheet(page, scan, layout::kHdr, hdr, "lamps", "One view under every lamp", o,
             [&](const std::string& f) { return f.rfind(view + "_a", 0) == 0; });
  } else {
    page.Missing("HDR images", "srf acquire RIG --out " + name);
  }
  if (!plates.empty())
    ExrSheet(page, scan, layout::kBackgrounds, plates, "backgrounds", "Background plates", o,
             [](const std::string&) { return true; });
  std::vector<std::pair<std::string, acquire::ResponseCurve>> curves;
  for (const std::string& f : scan.ListFiles(layout::kResponses))
    if (f.ends_with(".json"))
      curves.emplace_back(fs::path(f).stem().string(),
                          acquire::ResponseFromJson(ReadFile(scan.Path(f)), scan.Path(f).string()));
  if (!curves.empty())
    page.Picture("response", ResponsePlot(curves), "Recovered camera response g(z) = ln f⁻¹(z)");
  page.EndSection();
}

void CalibrationSection(Page& page, const ScanFolder& scan, const std::string& name) {
  page.Section("Calibration");
  if (fs::exists(scan.Path(layout::kCalibratedRig))) {
    if (fs::exists(scan.Path(layout::kCalibReport))) {
      const json r = json::parse(ReadFile(scan.Path(layout::kCalibReport)), nullptr, false);
      if (!r.is_discarded()) page.Table({"quantity", "value"}, NumberRows(r));
    }
    PngsOf(page, scan, layout::kCalib, "calib");
  } else {
    page.Missing("The calibration", "srf calibrate " + name);
  }
  page.EndSection();
}

void HullSection(Page& page, const ScanFolder& scan, const std::string& name) {
  page.Section("Silhouettes, hull and surfels");
  if (fs::exists(scan.Path(layout::kSurfels))) {
    PngsOf(page, scan, layout::kHull, "hull");
    const SurfelSet s = ReadSurfelsPly(scan.Path(layout::kSurfels));
    page.Picture("surfels", SurfelViews(s),
                 fmt::format("{} surfels, nearest to the viewer drawn", s.size()));
  } else {
    page.Missing("The hull and surfels", "srf build " + name);
  }
  page.EndSection();
}

void ReflectanceSection(Page& page, const ScanFolder& scan, const std::string& name) {
  page.Section("Compressed reflectance");
  if (fs::exists(scan.Path(layout::kReflectance))) {
    page.Table(
        {"file", "bytes"},
        {{layout::kReflectance, std::to_string(fs::file_size(scan.Path(layout::kReflectance)))}});
    PngsOf(page, scan, layout::kSrf, "srf");
  } else {
    page.Missing("The reflectance field", "srf build " + name);
  }
  page.EndSection();
}

// `srf sim score`'s report/score.json (pipeline/score.h): the renders against the simulator's
// truth. Only for a scan of a simulated rig; one that has not been scored says how.
void ScoreSection(Page& page, const ScanFolder& scan, const std::string& name) {
  const fs::path file = scan.Path(layout::kScoreReport);
  const bool exists = fs::exists(file);
  if (!exists) {
    const fs::path rig = scan.Path(layout::kRig);
    bool simulated = false;
    try {
      simulated = fs::exists(rig) && LoadRig(rig).sim.IsDefined();
    } catch (const std::exception&) {
      simulated = false;  // the scan section reports a bad rig file
    }
    if (!simulated) return;
  }
  page.Section("Renders against the simulator's truth");
  if (!exists) {
    page.Missing("The score", "srf sim score " + name + " --anim configs/anims/fig17.yaml");
    page.EndSection();
    return;
  }
  const json j = json::parse(ReadFile(file), nullptr, false);
  if (j.is_discarded() || !j.contains("summary") || !j.contains("frames")) {
    page.Text(
        fmt::format("<p class=missing>{} is not a score report.</p>\n", Escape(file.string())));
    page.EndSection();
    return;
  }
  const json& sum = j["summary"];
  page.Text(fmt::format(
      "<p>{} against its truth, frames {} to {}: PSNR mean {:.2f} dB, lowest "
      "{:.2f} dB (frame {}), SSIM mean {:.4f}, temporal PSNR {:.2f} dB; "
      "radiance scale {:.5g}.</p>\n",
      Escape(j.value("animation", std::string())), j["frames_range"][0].get<int>(),
      j["frames_range"][1].get<int>() - 1, sum.value("psnr_mean_db", 0.0),
      sum.value("psnr_min_db", 0.0), sum.value("worst_frame", -1), sum.value("ssim_mean", 0.0),
      sum.value("temporal_psnr_db", 0.0), j["radiance_scale"].value("k", 0.0)));
  std::vector<std::vector<std::string>> rows;
  for (const json& f : j["frames"])
    rows.push_back({std::to_string(f.value("frame", 0)),
                    fmt::format("{:.3f}", f.value("time_s", 0.0)),
                    fmt::format("{:.2f}", f.value("psnr_db", 0.0)),
                    fmt::format("{:.4f}", f.value("ssim", 0.0))});
  page.Table({"frame", "time (s)", "PSNR (dB)", "SSIM"}, rows);
  if (fs::exists(scan.Path(layout::kScoreSheet)))
    page.CopyPicture("score_errors", scan.Path(layout::kScoreSheet),
                     "|render − truth| × 4 on the object, frames spread over the animation");
  const fs::path worst =
      scan.Path(layout::kScoreDir) / fmt::format("frame_{:05d}.png", sum.value("worst_frame", -1));
  if (fs::exists(worst))
    page.CopyPicture("score_worst", worst,
                     "the lowest-PSNR frame: render | truth | |render − truth| × 4");
  page.EndSection();
}

// A contact sheet of the rendered PNG frames in o.frames.
void FramesSection(Page& page, const ReportOptions& o) {
  if (o.frames.empty()) return;
  page.Section("Rendered frames");
  std::vector<std::string> frames;
  if (fs::is_directory(o.frames))
    for (const auto& e : fs::directory_iterator(o.frames))
      if (e.is_regular_file() && e.path().extension() == ".png")
        frames.push_back(e.path().string());
  std::sort(frames.begin(), frames.end());
  if (frames.empty())
    throw InputError(o.frames, "--frames", "expected a folder with PNG frames (srf render --out)");
  std::vector<std::pair<std::string, cv::Mat>> items;
  for (const std::string& f : Spread(frames, o.max_thumbnails))
    items.emplace_back(fs::path(f).stem().string(), cv::imread(f, cv::IMREAD_COLOR));
  for (const auto& [label, im] : items)
    if (im.empty()) throw InputError(o.frames, label, "expected a readable PNG frame");
  page.Picture("frames", ContactSheet(items, 2 * o.thumbnail_px),
               fmt::format("{} of {} frames", items.size(), frames.size()));
  page.EndSection();
}

// The targets, figures and plots of a srf bench --out folder in o.bench.
void BenchSection(Page& page, const ReportOptions& o) {
  if (o.bench.empty()) return;
  page.Section("Benchmarks: run time against error");
  const fs::path results = fs::path(o.bench) / "results.json";
  if (!fs::exists(results))
    throw InputError(results.string(), "--bench", "expected a srf bench --out folder");
  const json r = json::parse(ReadFile(results), nullptr, false);
  if (r.is_discarded() || !r.contains("suites"))
    throw InputError(results.string(), "suites", "expected srf bench results");
  page.Text(fmt::format("<p>commit {}, machine {}</p>\n",
                        Escape(Number(r.value("commit", json("?")))),
                        Escape(r.value("machine", json::object()).dump())));
  for (const auto& [suite, s] : r["suites"].items()) {
    page.Text(fmt::format("<h3>{}</h3>\n", Escape(suite)));
    std::vector<std::vector<std::string>> targets, figures;
    for (const json& t : s.value("targets", json::array()))
      targets.push_back({t.value("name", "?"),
                         Number(t.value("value", json(0))) + " " + t.value("unit", ""),
                         t.value("op", "?") + " " + Number(t.value("target", json(0))),
                         t.value("met", false) ? "met" : "MISSED", t.value("source", "")});
    if (!targets.empty()) page.Table({"target", "value", "bound", "", "source"}, targets);
    for (const json& f : s.value("figures", json::array()))
      figures.push_back(
          {f.value("name", "?"), Number(f.value("value", json(0))), f.value("unit", "")});
    if (!figures.empty()) page.Table({"figure", "value", "unit"}, figures);
  }
  std::vector<fs::path> plots;
  for (const auto& e : fs::directory_iterator(o.bench))
    if (e.is_regular_file() && e.path().extension() == ".png") plots.push_back(e.path());
  std::sort(plots.begin(), plots.end());
  for (const fs::path& p : plots)
    page.CopyPicture("bench_" + p.stem().string(), p, p.filename().string());
  page.EndSection();
}

}  // namespace

ReportSummary WriteReport(const fs::path& root, const ReportOptions& o) {
  const ScanFolder scan = ScanFolder::Open(root);
  const fs::path dir = o.out.empty() ? scan.Path(layout::kReport) : fs::path(o.out);
  Page page(dir);
  const std::string name = fs::absolute(root).lexically_normal().filename().string();
  // Hints name the scan as it was given, so they run from where the user is.
  const std::string typed = root.string();

  ScanSection(page, root, scan, typed);
  CapturedViewsSection(page, scan, typed, o);
  CalibrationSection(page, scan, typed);
  HullSection(page, scan, typed);
  ReflectanceSection(page, scan, typed);
  FramesSection(page, o);
  ScoreSection(page, scan, typed);
  BenchSection(page, o);

  const std::string html = fmt::format(
      "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>srfkit report: {}</title>\n{}"
      "</head>\n<body>\n<h1>srfkit report: {}</h1>\n{}{}</body></html>\n",
      Escape(name), kStyle, Escape(name), page.html(), kCheckScript);
  ReportSummary summary = page.summary();
  summary.index = dir / "index.html";
  WriteFileAtomic(summary.index, html);
  return summary;
}

}  // namespace srf::bench
