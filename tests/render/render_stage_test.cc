// The render stage (render/render_stage.h) records itself in scan.json like the other stages: a
// second run with the same options is skipped, a changed option or a forced run renders again.

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "render/render_stage.h"
#include "scan/scan_folder.h"
#include "tests/render/sim_scan_fixture.h"

namespace srf::render {
namespace {

TEST(RenderStage, RecordsItselfSkipsWhenUpToDateAndRerendersAChangedOption) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_render_stage_{}", ::getpid());
  fs::remove_all(dir);
  const std::string yaml = testing::TinyRigYaml(48, 3, 4, 2, 1);
  auto world = sim::SimWorld::FromRig(ParseRig(YAML::Load(yaml), "tiny.yaml"));
  testing::SimScanOptions so;
  so.spacing_m = 0.005;
  const fs::path scan = dir / "scan";
  testing::WriteSimScan(*world, yaml, scan, so);
  const fs::path anim = dir / "spin.yaml";
  WriteFileAtomic(anim,
                  "fps: 4\nframes: 3\ncamera: {view: 3, width: 40, height: 40}\n"
                  "lights:\n  - {type: point, position_m: [1, 0.5, 1], color: [1, 0.5, 0.2]}\n");
  RenderStageOptions o;
  o.animation = anim.string();
  o.video = false;
  o.quiet = true;

  const RenderStageResult first = RenderScan(scan, o);
  EXPECT_FALSE(first.skipped);
  EXPECT_EQ(first.job.frames, 3);
  EXPECT_EQ(first.frames_dir, scan / "render/spin");
  EXPECT_TRUE(fs::exists(scan / "render/spin/frame_00002.png"));
  EXPECT_TRUE(fs::exists(scan / "render/spin_contact_sheet.png"));
  EXPECT_TRUE(first.video.empty());
  const ScanFolder folder = ScanFolder::Open(scan);
  const nlohmann::json* rec = folder.LastRecord("render");
  ASSERT_NE(rec, nullptr);
  EXPECT_EQ((*rec)["status"], "ok");
  EXPECT_EQ((*rec)["options"]["exposure"], "auto");
  EXPECT_EQ((*rec)["options"]["video"], false);
  EXPECT_TRUE((*rec)["outputs"].contains("render/spin_contact_sheet.png"));
  EXPECT_TRUE((*rec)["inputs"].contains("srf/reflectance.srfr"));

  EXPECT_TRUE(RenderScan(scan, o).skipped);
  EXPECT_FALSE(RenderScan(scan, o, Force::kAlways).skipped);

  RenderStageOptions changed = o;
  changed.render.k_views = 3;  // not the default
  const RenderStageResult again = RenderScan(scan, changed);
  EXPECT_FALSE(again.skipped);
  EXPECT_EQ(again.job.frames, 3);
  EXPECT_TRUE(RenderScan(scan, changed).skipped);

  // A frame changed under the stage makes it stale.
  WriteFileAtomic(scan / "render/spin/frame_00001.png", "not a frame");
  EXPECT_FALSE(RenderScan(scan, changed).skipped);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf::render
