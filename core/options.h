#pragma once
// One options struct per stage, filled from a config file and from flags alike.
//
// A stage's options struct lists its fields once, in Visit(), with the help text:
//
//   struct HullOptions {
//     int depth = 8;           // octree depth
//     double tolerance = 0;    // views allowed to reject a cell
//     template <typename V> void Visit(V&& v) {
//       v("depth", depth, "octree depth of the finest cell");
//       v("tolerance", tolerance, "views allowed to reject a cell");
//     }
//     std::string Check() const;  // "" when valid, else what is wrong
//   };
//
// OptionsFromYaml fills it from a mapping and rejects unknown keys; AddOptionFlags registers one
// flag per field (--depth, names with '_' become '-') on a CLI11 app; ApplyOptionFlags copies the
// flags the user gave over the config values (flags win); OptionsToJson writes the effective
// options beside a stage's output. Supported field types: bool, int, int64_t, uint64_t, double,
// std::string.

#include <map>
#include <string>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/yaml_map.h"

namespace srf {

inline std::string FlagName(const std::string& key) {
  std::string f = key;
  for (char& c : f)
    if (c == '_') c = '-';
  return "--" + f;
}

// Parses a flag's text into a field, with the same checks as a YAML scalar.
template <typename T>
void ParseFlagValue(const std::string& flag, const std::string& text, T* out) {
  YAML::Node n(text);
  *out = ConvertScalar<T>(n, "<command line>", flag);
}

template <typename Options>
void OptionsFromYaml(const YAML::Node& node, const std::string& file, const std::string& path,
                     Options* options) {
  YamlMap m(node, file, path);
  options->Visit([&](const char* key, auto& field, const char*) {
    using T = std::decay_t<decltype(field)>;
    field = m.Get<T>(key, field);
  });
  m.Finish();
}

// Holds the text of each flag the user gave, keyed by option name.
struct OptionFlags {
  std::map<std::string, std::string> given;
};

template <typename Options>
void AddOptionFlags(CLI::App* app, const Options& defaults, OptionFlags* flags) {
  Options copy = defaults;
  copy.Visit([&](const char* key, auto& field, const char* help) {
    using T = std::decay_t<decltype(field)>;
    std::string def;
    if constexpr (std::is_same_v<T, std::string>)
      def = field;
    else if constexpr (std::is_same_v<T, bool>)
      def = field ? "true" : "false";
    else
      def = fmt::format("{}", field);
    const std::string name = key;
    app->add_option_function<std::string>(
           FlagName(key), [flags, name](const std::string& v) { flags->given[name] = v; },
           fmt::format("{} (default: {})", help, def.empty() ? "\"\"" : def))
        ->type_name(std::is_same_v<T, bool>       ? "BOOL"
                    : std::is_integral_v<T>       ? "INT"
                    : std::is_floating_point_v<T> ? "NUM"
                                                  : "TEXT");
  });
}

template <typename Options>
void ApplyOptionFlags(const OptionFlags& flags, Options* options) {
  options->Visit([&](const char* key, auto& field, const char*) {
    auto it = flags.given.find(key);
    if (it != flags.given.end()) ParseFlagValue(FlagName(key), it->second, &field);
  });
}

template <typename Options>
nlohmann::json OptionsToJson(const Options& options) {
  nlohmann::json j = nlohmann::json::object();
  Options copy = options;
  copy.Visit([&](const char* key, auto& field, const char*) { j[key] = field; });
  return j;
}

template <typename Options>
std::string OptionsToYaml(const Options& options) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  Options copy = options;
  copy.Visit([&](const char* key, auto& field, const char*) {
    out << YAML::Key << key << YAML::Value << field;
  });
  out << YAML::EndMap;
  return out.c_str();
}

// Throws InputError("<options>", ...) when Check() reports a problem.
template <typename Options>
void CheckOptions(const Options& options, const std::string& where = "<options>") {
  const std::string msg = options.Check();
  if (!msg.empty()) throw InputError(where, "", msg);
}

}  // namespace srf
