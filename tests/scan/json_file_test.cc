#include "scan/json_file.h"

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/fs.h"

namespace srf {
namespace {

class JsonFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("srf_json_file_test_{}", ::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "hdr");
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// A manifest-like document with what a record can hold: nesting, empty containers, floats,
// large integers, escapes and UTF-8.
nlohmann::json Sample() {
  nlohmann::json stages = nlohmann::json::array();
  for (int s = 0; s < 3; ++s) {
    nlohmann::json inputs = nlohmann::json::object();
    for (int i = 0; i < 200; ++i)
      inputs[fmt::format("hdr/cam{}/s{:03d}_a00_l0{}.exr", s, i, i % 4)] = std::string(64, 'a' + s);
    stages.push_back({{"stage", fmt::format("build-{}", s)},
                      {"inputs", inputs},
                      {"outputs", nlohmann::json::object()},
                      {"options", {{"error", 0.01}, {"depth", 8}, {"list", {1.5, -2, 1e-7}}}},
                      {"seconds", 12.345678901234},
                      {"note", "tab\t \"quote\" back\\slash caf\u00e9 \u2192"},
                      {"big", uint64_t(1) << 63},
                      {"none", nullptr},
                      {"empty", nlohmann::json::array()}});
  }
  return {{"format", "srfkit-scan"}, {"format_version", 1}, {"stages", stages}};
}

TEST_F(JsonFileTest, WritesTheBytesOfDump) {
  const nlohmann::json j = Sample();
  WriteJsonAtomic(dir_ / "pretty.json", j, 2);
  EXPECT_EQ(ReadFile(dir_ / "pretty.json"), j.dump(2) + "\n");
  WriteJsonAtomic(dir_ / "compact.json", j, -1);
  EXPECT_EQ(ReadFile(dir_ / "compact.json"), j.dump() + "\n");
  // Replacing a file keeps no temporary beside it.
  WriteJsonAtomic(dir_ / "pretty.json", nlohmann::json::object(), 2);
  EXPECT_EQ(ReadFile(dir_ / "pretty.json"), "{}\n");
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) files += e.is_regular_file();
  EXPECT_EQ(files, 2);
}

TEST_F(JsonFileTest, AFolderInTheWayIsAnErrorAndNothingIsLeft) {
  fs::create_directories(dir_ / "taken.json" / "inside");
  EXPECT_THROW(WriteJsonAtomic(dir_ / "taken.json", Sample(), 2), std::exception);
  int entries = 0;
  for (const auto& e : fs::directory_iterator(dir_)) entries += e.path().filename() != "hdr";
  EXPECT_EQ(entries, 1);  // taken.json itself, no temporary
}

}  // namespace
}  // namespace srf
