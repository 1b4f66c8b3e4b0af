// Sharded rendering (render/render_job.h): shards in any order and a rerun give the frames of one
// process byte for byte; the encode step names the shard of each missing frame and gathers the
// shards' records into render.json.

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "render/render_job.h"
#include "tests/render/sim_scan_fixture.h"

namespace srf::render {
namespace {

TEST(RenderShards, InAnyOrderWithARerunEqualOneProcessAndEncodeNamesTheMissingShard) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_render_shard_{}", ::getpid());
  fs::remove_all(dir);
  const std::string yaml = testing::TinyRigYaml(48, 3, 4, 2, 2);
  auto world = sim::SimWorld::FromRig(ParseRig(YAML::Load(yaml), "tiny.yaml"));
  testing::SimScanOptions so;
  so.spacing_m = 0.005;
  testing::WriteSimScan(*world, yaml, dir / "scan", so);
  const fs::path anim = dir / "anim.yaml";
  WriteFileAtomic(anim,
                  "fps: 6\nframes: 6\ncamera: {view: 3, width: 40, height: 40}\n"
                  "lights:\n  - {type: point, position_m: [1, 0.5, 1], color: [1, 0.5, 0.2]}\n"
                  "warps:\n  - type: twist\n    keys:\n"
                  "      - {time_s: 0, angle_deg_per_m: 0}\n"
                  "      - {time_s: 1, angle_deg_per_m: 250}\n");
  RenderJob one;
  one.scan = dir / "scan";
  one.animation = anim.string();
  one.out_dir = dir / "one";
  one.quiet = true;
  ASSERT_EQ(RunRenderJob(one, {}).frames, 6);

  RenderJob job = one;
  job.out_dir = dir / "sharded";
  job.shards = 3;
  for (int shard : {2, 0}) {
    job.shard = shard;
    EXPECT_EQ(RunRenderJob(job, {}).frames, 2);
  }
  try {
    EncodeRenderedFrames(job);
    FAIL() << "encoded without shard 1";
  } catch (const RuntimeError& e) {
    EXPECT_NE(std::string(e.what()).find("2 of 6 frames missing"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("shard 1/3: frames 1,4"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(job.out_dir / "render.json"));
  job.shard = 1;
  RunRenderJob(job, {});
  job.shard = 2;  // run again, as Slurm does after a pre-emption
  RunRenderJob(job, {});
  EXPECT_EQ(EncodeRenderedFrames(job), 6);
  for (int i = 0; i < 6; ++i)
    for (const char* ext : {"exr", "png"}) {
      const std::string f = fmt::format("frame_{:05}.{}", i, ext);
      EXPECT_EQ(ReadFile(job.out_dir / f), ReadFile(one.out_dir / f)) << f;
    }
  const nlohmann::json doc = nlohmann::json::parse(ReadFile(job.out_dir / "render.json"));
  ASSERT_EQ(doc["frames"].size(), 6u);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(doc["frames"][size_t(i)]["frame"], i);
  EXPECT_EQ(doc["shards"], 3);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf::render
