#include "core/yaml_map.h"

#include <string>

#include <gtest/gtest.h>

namespace srf {
namespace {

std::string ErrorOf(const std::string& yaml, const std::string& key) {
  YamlMap m(YamlMap::LoadString(yaml, "w.yaml"), "w.yaml", "warps[0]");
  try {
    m.Get<double>(key);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// A misspelt required key: the unknown key is the error, at its line, with the key it should be.
TEST(YamlMap, MissingRequiredKeyNamesTheMisspeltOne) {
  EXPECT_EQ(ErrorOf("time_s: 0\namplitud_m: 0.01\n", "amplitude_m"),
            "w.yaml:2: warps[0].amplitud_m: unknown key; did you mean \"amplitude_m\"? "
            "(amplitude_m: required key is missing)");
  // Nothing like it: the missing key is the error.
  EXPECT_EQ(ErrorOf("time_s: 0\n", "amplitude_m"),
            "w.yaml:1: warps[0].amplitude_m: required key is missing");
  // Keys that differ in a digit, and short keys, are siblings rather than typos.
  EXPECT_EQ(ErrorOf("lamp1: 0\n", "lamp0"), "w.yaml:1: warps[0].lamp0: required key is missing");
  EXPECT_EQ(ErrorOf("fy: 800\n", "fx"), "w.yaml:1: warps[0].fx: required key is missing");
}

TEST(YamlMap, UnknownKeySuggestsTheNearestKnownOne) {
  YamlMap m(YamlMap::LoadString("depth: 8\ndepht: 9\n", "c.yaml"), "c.yaml");
  m.Get<int>("depth");
  try {
    m.Finish();
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "c.yaml:2: depht: unknown key; did you mean \"depth\"? (known keys here: depth)");
  }
}

}  // namespace
}  // namespace srf
