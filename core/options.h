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
// std::string, and enums with a name table (core/enum_names.h): read and written by name, their
// flag's help listing the names.

#include <map>
#include <string>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/enum_names.h"
#include "core/error.h"
#include "core/yaml_map.h"

namespace srf {

inline std::string FlagName(const std::string& key) {
  std::string f = key;
  for (char& c : f)
    if (c == '_') c = '-';
  return "--" + f;
}

// Parses the text of option `key`'s flag into a field, with the same checks as a YAML scalar; the
// error names the flag as the user typed it (--lamp-model, not lamp_model).
template <typename T>
void ParseFlagValue(const std::string& key, const std::string& text, T* out) {
  if constexpr (NamedEnum<T>) {
    *out = EnumFromName<T>(text, "<command line>", FlagName(key));
  } else {
    YAML::Node n(text);
    *out = ConvertScalar<T>(n, "<command line>", FlagName(key));
  }
}

template <typename Options>
void OptionsFromYaml(const YAML::Node& node, const std::string& file, const std::string& path,
                     Options* options) {
  YamlMap m(node, file, path);
  options->Visit([&](const char* key, auto& field, const char*) {
    using T = std::decay_t<decltype(field)>;
    if constexpr (NamedEnum<T>) {
      const auto text = m.Get<std::string>(key, std::string(NameOf(field)));
      if (!ParseName(text, &field))
        throw m.ErrorAt(key, fmt::format("expected {}, got \"{}\"", NameList<T>(), text));
    } else {
      field = m.Get<T>(key, field);
    }
  });
  m.Finish();
}

// Holds the text of each flag the user gave, keyed by option name.
struct OptionFlags {
  std::map<std::string, std::string> given;
};

// A field's help with its default; an enum's with each name and what it means.
template <typename T>
std::string FlagHelp(const char* help, const T& field) {
  std::string def;
  if constexpr (NamedEnum<T>)
    return fmt::format("{}: {} (default: {})", help, NameHelp<T>(), NameOf(field));
  else if constexpr (std::is_same_v<T, std::string>)
    def = field;
  else if constexpr (std::is_same_v<T, bool>)
    def = field ? "true" : "false";
  else
    def = fmt::format("{}", field);
  return fmt::format("{} (default: {})", help, def.empty() ? "\"\"" : def);
}

template <typename Options>
void AddOptionFlags(CLI::App* app, const Options& defaults, OptionFlags* flags) {
  Options copy = defaults;
  copy.Visit([&](const char* key, auto& field, const char* help) {
    using T = std::decay_t<decltype(field)>;
    const std::string name = key;
    CLI::Option* option = app->add_option_function<std::string>(
        FlagName(key), [flags, name](const std::string& v) { flags->given[name] = v; },
        FlagHelp(help, field));
    if constexpr (NamedEnum<T>)
      option->type_name(NameList<T>("|", "|"));
    else
      option->type_name(std::is_same_v<T, bool>       ? "BOOL"
                        : std::is_integral_v<T>       ? "INT"
                        : std::is_floating_point_v<T> ? "NUM"
                                                      : "TEXT");
  });
}

template <typename Options>
void ApplyOptionFlags(const OptionFlags& flags, Options* options) {
  options->Visit([&](const char* key, auto& field, const char*) {
    auto it = flags.given.find(key);
    if (it != flags.given.end()) ParseFlagValue(key, it->second, &field);
  });
}

template <typename Options>
nlohmann::json OptionsToJson(const Options& options) {
  nlohmann::json j = nlohmann::json::object();
  Options copy = options;
  copy.Visit([&](const char* key, auto& field, const char*) {
    if constexpr (NamedEnum<std::decay_t<decltype(field)>>)
      j[key] = NameOf(field);
    else
      j[key] = field;
  });
  return j;
}

template <typename Options>
std::string OptionsToYaml(const Options& options) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  Options copy = options;
  copy.Visit([&](const char* key, auto& field, const char*) {
    if constexpr (NamedEnum<std::decay_t<decltype(field)>>)
      out << YAML::Key << key << YAML::Value << NameOf(field);
    else
      out << YAML::Key << key << YAML::Value << field;
  });
  out << YAML::EndMap;
  return out.c_str();
}

// An options struct with Visit() (some, like the pipeline's, only have Check()).
template <typename Options>
concept VisitableOptions = requires(Options o) {
  o.Visit([](const char*, auto&, const char*) {});
};

// Throws InputError("<options>", ...) when Check() reports a problem. Check() names the field by
// its key ("exposures_us: ..."); for options given as flags (`where` "<flags>" or "<command
// line>") the message names the flag instead ("--exposures-us: ...").
template <typename Options>
void CheckOptions(const Options& options, const std::string& where = "<options>") {
  std::string msg = options.Check();
  if (msg.empty()) return;
  if constexpr (VisitableOptions<Options>) {
    if (where != "<flags>" && where != "<command line>") throw InputError(where, "", msg);
    Options copy = options;
    bool renamed = false;
    copy.Visit([&](const char* key, auto&, const char*) {
      const std::string prefix = std::string(key) + ":";
      if (!renamed && msg.rfind(prefix, 0) == 0) {
        msg = FlagName(key) + msg.substr(prefix.size() - 1);
        renamed = true;
      }
    });
  }
  throw InputError(where, "", msg);
}

}  // namespace srf
