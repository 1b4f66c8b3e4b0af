#pragma once
// `srf report SCAN`: one static HTML page a person opens to see a scan — what each stage made and
// how well. Pictures rather than numbers where a person would rather look:
// contact sheets of the captured views and background plates, the recovered response curves,
// the calibration's residual plot, the silhouettes, the surfels seen from three sides, the
// compression error maps, rendered frames, and the benchmark's tables and plots.
//
// The page and every picture go into one folder (default SCAN/report/: index.html and img/), with
// relative links only, so the folder can be copied or served as it is. A stage that has not run
// says which command makes it. Every file is written atomically; the inputs are only read.

#include <string>

#include "core/fs.h"

namespace srf::bench {

struct ReportOptions {
  std::string out;          // the report folder; "" = SCAN/report
  std::string bench;        // a `srf bench --out` folder: results.json and its plots
  std::string frames;       // a `srf render --out` folder: its PNG frames
  int max_thumbnails = 36;  // pictures per contact sheet
  int thumbnail_px = 160;   // width of a thumbnail
  template <typename V>
  void Visit(V&& v) {
    v("out", out, "report folder (default: SCAN/report)");
    v("bench", bench, "a srf bench --out folder to include (results.json, plots)");
    v("frames", frames, "a srf render --out folder whose PNG frames to include");
    v("max_thumbnails", max_thumbnails, "most pictures per contact sheet");
    v("thumbnail_px", thumbnail_px, "width of a contact-sheet thumbnail in pixels");
  }
  std::string Check() const;
};

struct ReportSummary {
  fs::path index;    // the page
  int pictures = 0;  // <img> elements on it (each a file in img/)
  int sections = 0;  // sections with content
  int missing = 0;   // sections whose stage has not run
};

// Reads the scan (InputError when it is not one) and writes the report.
ReportSummary WriteReport(const fs::path& scan, const ReportOptions& options);

}  // namespace srf::bench
