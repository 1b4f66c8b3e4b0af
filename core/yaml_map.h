#pragma once
// Typed, checked access to one YAML mapping of a config file. Every error names the file, the
// key path and its line, and says what was expected:
//   configs/rigs/x.yaml:14: cameras[1].width: expected a positive integer, got "-3"
// Keys never asked for are rejected by Finish() ("unknown key"), so a misspelled key is an
// error, not a silently ignored setting.
//
//   YamlMap m(root, "rig.yaml");
//   int n = m.Get<int>("count", Check::kPositive);
//   double d = m.Get<double>("distance_m", 1.0);   // optional with default
//   m.Finish();

#include <optional>
#include <set>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "core/error.h"

namespace srf {

enum class Check { kAny, kPositive, kNonNegative };

class YamlMap {
 public:
  // Throws InputError unless node is a mapping. path is the key path of the node ("" at root).
  YamlMap(const YAML::Node& node, std::string file, std::string path = {});

  // Loads and parses a YAML file; a syntax error is an InputError with its line.
  static YAML::Node LoadFile(const std::string& file);
  // Parses YAML text; `file` names it in errors.
  static YAML::Node LoadString(const std::string& text, const std::string& file);

  bool Has(const std::string& key) const;
  // Required scalar.
  template <typename T>
  T Get(const std::string& key, Check check = Check::kAny);
  // Optional scalar with a default.
  template <typename T>
  T Get(const std::string& key, const T& fallback, Check check = Check::kAny);
  template <typename T>
  std::vector<T> GetList(const std::string& key, Check check = Check::kAny);
  // A fixed-size numeric vector, e.g. [x, y, z].
  std::vector<double> GetVector(const std::string& key, size_t size);
  YamlMap Map(const std::string& key);
  std::optional<YamlMap> OptionalMap(const std::string& key);
  std::vector<YamlMap> MapList(const std::string& key);
  // The raw node of a key (marked as known), for sections another module parses.
  YAML::Node Raw(const std::string& key);

  // Rejects every key that was not asked for.
  void Finish() const;

  InputError ErrorAt(const std::string& key, const std::string& expected) const;
  const std::string& file() const { return file_; }
  std::string KeyPath(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }
  int line() const { return node_.Mark().line + 1; }

 private:
  YAML::Node Lookup(const std::string& key) const;
  // A required `key` that is absent: when a key not asked for is a likely typo of it
  // ("amplitud_m"), that key is the error, else the missing one.
  InputError MissingError(const std::string& key, const std::string& what) const;
  YAML::Node node_;
  std::string file_, path_;
  mutable std::set<std::string> used_;
};

// Converts one scalar node; `where` is the key path used in the error.
template <typename T>
T ConvertScalar(const YAML::Node& node, const std::string& file, const std::string& where,
                Check check = Check::kAny);

}  // namespace srf
