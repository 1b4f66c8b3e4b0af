// Sharded compression (build/shard.h): shards in any order, one rerun, a stale part, the merge
// byte for byte against a single-process build, and `srf verify` naming the missing shard.

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "build/shard.h"
#include "build/stage.h"
#include "build/verify.h"
#include "core/error.h"
#include "core/shard.h"
#include "scan/layout.h"
#include "scan/reflectance_file.h"
#include "scan/scan_folder.h"
#include "tests/build/sim_fixture.h"

namespace srf::build {
namespace {

TEST(Shard, ParsesIndexOverCountAndTheSlurmEnvironment) {
  const Shard s = ParseShard("2/4", "--shard");
  EXPECT_EQ(s.index, 2);
  EXPECT_EQ(s.count, 4);
  EXPECT_EQ(s.Items(0, 11), (std::vector<int>{2, 6, 10}));
  EXPECT_EQ(s.Items(3, 7), (std::vector<int>{6}));
  for (const char* bad : {"4/4", "1/0", "-1/3", "1/", "a/b", "2", "1/3x", ""})
    EXPECT_THROW(ParseShard(bad, "--shard"), InputError) << bad;
  std::map<std::string, std::string> env = {
      {"SLURM_ARRAY_TASK_ID", "7"}, {"SLURM_ARRAY_TASK_COUNT", "4"}, {"SLURM_ARRAY_TASK_MIN", "5"}};
  auto get = [&](const char* name) -> const char* {
    auto it = env.find(name);
    return it == env.end() ? nullptr : it->second.c_str();
  };
  const Shard t = ParseShard("slurm", "--shard", get);
  EXPECT_EQ(t.index, 2);  // task 7 of an array 5-8
  EXPECT_EQ(t.count, 4);
  env["SLURM_ARRAY_TASK_ID"] = "9";  // beyond 5-8
  EXPECT_THROW(ParseShard("slurm", "--shard", get), InputError);
  env.clear();  // not inside an array task
  EXPECT_THROW(ParseShard("slurm", "--shard", get), InputError);
}

class ShardedBuild : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / fmt::format("srf_shard_{}", ::getpid());
    fs::remove_all(root_);
    const std::string text = testing::SmallRigYaml(3, 2, 96, "doll");
    auto world = sim::SimWorld::FromRig(ParseRig(YAML::Load(text), "small.yaml"));
    sim::WriteTruthScan(*world, text, root_ / "single");
    fs::copy(root_ / "single", root_ / "sharded", fs::copy_options::recursive);
    options_.hull.depth = 6;
  }
  void TearDown() override { fs::remove_all(root_); }
  fs::path root_;
  BuildOptions options_;
};

bool Mentions(const VerifyReport& r, const std::string& what) {
  return r.Summary().find(what) != std::string::npos;
}

TEST_F(ShardedBuild, ShardsInAnyOrderWithARerunMergeToTheSingleProcessFile) {
  const fs::path single = root_ / "single", sharded = root_ / "sharded";
  const BuildReport one = RunBuild(single, options_, Force::kIfStale);
  ASSERT_TRUE(one.compressed);
  const int views = int(one.pca.views.size());
  ASSERT_EQ(views, 18);

  // A shard before the silhouettes exist says what to run first.
  try {
    RunBuildShard(sharded, options_, {0, 3}, Force::kIfStale);
    FAIL() << "a shard ran without silhouettes";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--steps silhouettes"), std::string::npos) << e.what();
  }
  BuildSteps first;
  ASSERT_TRUE(first.Parse("silhouettes"));
  RunBuild(sharded, options_, Force::kIfStale, first);

  // Shard 2 with other options: its parts are stale for the real run and must not be merged.
  BuildOptions other = options_;
  other.pca.pca_error = 0.05;
  EXPECT_EQ(RunBuildShard(sharded, other, {2, 3}, Force::kIfStale).pca.views.size(), 6u);
  // Then shards 1 and 2 (2 rerun with the right options), not 0.
  EXPECT_EQ(RunBuildShard(sharded, options_, {1, 3}, Force::kIfStale).views,
            (std::vector<int>{1, 4, 7, 10, 13, 16}));
  const BuildShardReport rerun = RunBuildShard(sharded, options_, {2, 3}, Force::kIfStale);
  EXPECT_EQ(rerun.pca.views.size(), 6u);  // the stale parts are compressed again
  EXPECT_EQ(rerun.reused, 0);
  const BuildShardReport again = RunBuildShard(sharded, options_, {2, 3}, Force::kIfStale);
  EXPECT_EQ(again.reused, 6);  // now current: kept
  EXPECT_TRUE(again.pca.views.empty());

  VerifyReport vr = VerifyScan(sharded);
  EXPECT_TRUE(Mentions(vr, "shard 0/3 missing: no intact part for views 0,3,6,9,12,15"))
      << vr.Summary();
  EXPECT_FALSE(Mentions(vr, "shard 1/3")) << vr.Summary();
  EXPECT_FALSE(Mentions(vr, "shard 2/3")) << vr.Summary();

  // The merge refuses while shard 0 is missing, and names it.
  BuildSteps merge;
  merge.require_parts = true;
  try {
    RunBuild(sharded, options_, Force::kIfStale, merge);
    FAIL() << "merged without shard 0";
  } catch (const RuntimeError& e) {
    EXPECT_NE(std::string(e.what()).find("shard 0/3 (views 0,3,6,9,12,15)"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(sharded / layout::kReflectance));

  // A damaged part of a finished shard is reported as that shard missing.
  RunBuildShard(sharded, options_, {0, 3}, Force::kIfStale);
  const fs::path part = sharded / layout::ViewPartFile(4);
  const std::string good = ReadFile(part);
  std::string bad = good;
  bad[bad.size() / 2] ^= 0x01;
  WriteFileAtomic(part, bad);
  vr = VerifyScan(sharded);
  EXPECT_TRUE(Mentions(vr, "shard 1/3 missing: no intact part for views 4")) << vr.Summary();
  WriteFileAtomic(part, good);
  vr = VerifyScan(sharded);
  EXPECT_TRUE(vr.ok()) << vr.Summary();

  const BuildReport merged = RunBuild(sharded, options_, Force::kIfStale, merge);
  EXPECT_EQ(merged.views_from_parts, views);
  // The refused merge ran the hull and surfels before it reached the compression.
  EXPECT_EQ(merged.ran, (std::vector<std::string>{"build-reflectance"}));
  EXPECT_EQ(ReadFile(sharded / layout::kReflectance), ReadFile(single / layout::kReflectance));
  EXPECT_EQ(merged.pca.total.compressed_bytes, one.pca.total.compressed_bytes);
  EXPECT_EQ(merged.pca.total.mask_sse, one.pca.total.mask_sse);
  EXPECT_FALSE(fs::exists(sharded / layout::kParts));
  vr = VerifyScan(sharded);
  EXPECT_TRUE(vr.ok()) << vr.Summary();
  for (const char* f : {"hull/hull.ply", "hull/surfels.ply", "hull/visibility/cam1/s002.exr"})
    EXPECT_EQ(ReadFile(sharded / f), ReadFile(single / f)) << f;
}

TEST_F(ShardedBuild, APlainBuildMergesTheFinishedShardsAndCompressesTheRest) {
  const fs::path single = root_ / "single", sharded = root_ / "sharded";
  BuildSteps until;
  ASSERT_TRUE(until.Parse("silhouettes,hull"));
  RunBuild(single, options_, Force::kIfStale);
  RunBuild(sharded, options_, Force::kIfStale, until);
  RunBuildShard(sharded, options_, {1, 4}, Force::kIfStale);
  const BuildReport r = RunBuild(sharded, options_, Force::kIfStale);
  EXPECT_EQ(r.views_from_parts, 5);  // views 1, 5, 9, 13, 17
  EXPECT_EQ(r.ran, (std::vector<std::string>{"build-surfels", "build-reflectance"}));
  EXPECT_EQ(ReadFile(sharded / layout::kReflectance), ReadFile(single / layout::kReflectance));
}

}  // namespace
}  // namespace srf::build
