#include "core/yaml_map.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>

#include <fmt/format.h>

#include "core/nearest.h"

namespace srf {
namespace {

int LineOf(const YAML::Node& n) { return n.Mark().line >= 0 ? n.Mark().line + 1 : 0; }

std::string Shown(const YAML::Node& n) {
  if (n.IsScalar()) return fmt::format("\"{}\"", n.Scalar());
  if (n.IsSequence()) return "a list";
  if (n.IsMap()) return "a mapping";
  return "nothing";
}

// "a positive integer", "a number", "true or false" ...
template <typename T>
std::string Expected(Check check) {
  if constexpr (std::is_same_v<T, bool>) return "true or false";
  if constexpr (!std::is_arithmetic_v<T>) return "a string";
  const char* noun = std::is_integral_v<T> ? "integer" : "number";
  if (check == Check::kPositive) return fmt::format("a positive {}", noun);
  if (check == Check::kNonNegative) return fmt::format("a non-negative {}", noun);
  return std::is_integral_v<T> ? "an integer" : "a number";
}

}  // namespace

template <typename T>
T ConvertScalar(const YAML::Node& node, const std::string& file, const std::string& where,
                Check check) {
  auto fail = [&]() {
    return InputError(file, where,
                      fmt::format("expected {}, got {}", Expected<T>(check), Shown(node)),
                      LineOf(node));
  };
  if (!node.IsScalar()) throw fail();
  T value{};
  try {
    if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
      // yaml-cpp would read 2.5 as 2 via stream extraction for some types; parse strictly.
      const std::string& s = node.Scalar();
      size_t pos = 0;
      const long long v = std::stoll(s, &pos, 0);
      if (pos != s.size()) throw fail();
      if (v < static_cast<long long>(std::numeric_limits<T>::min()) ||
          (v > 0 && static_cast<unsigned long long>(v) >
                        static_cast<unsigned long long>(std::numeric_limits<T>::max())))
        throw fail();
      value = static_cast<T>(v);
    } else {
      value = node.as<T>();
    }
  } catch (const InputError&) {
    throw;
  } catch (const std::exception&) {
    throw fail();
  }
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(value)) throw fail();
  }
  if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
    if (check == Check::kPositive && !(value > 0)) throw fail();
    if (check == Check::kNonNegative && !(value >= 0)) throw fail();
  }
  return value;
}

template bool ConvertScalar<bool>(const YAML::Node&, const std::string&, const std::string&, Check);
template int ConvertScalar<int>(const YAML::Node&, const std::string&, const std::string&, Check);
template int64_t ConvertScalar<int64_t>(const YAML::Node&, const std::string&, const std::string&,
                                        Check);
template uint64_t ConvertScalar<uint64_t>(const YAML::Node&, const std::string&, const std::string&,
                                          Check);
template double ConvertScalar<double>(const YAML::Node&, const std::string&, const std::string&,
                                      Check);
template std::string ConvertScalar<std::string>(const YAML::Node&, const std::string&,
                                                const std::string&, Check);

YamlMap::YamlMap(const YAML::Node& node, std::string file, std::string path)
    : node_(node), file_(std::move(file)), path_(std::move(path)) {
  if (!node_.IsMap())
    throw InputError(file_, path_.empty() ? "(top level)" : path_,
                     fmt::format("expected a mapping of keys, got {}", Shown(node_)),
                     LineOf(node_));
}

YAML::Node YamlMap::LoadFile(const std::string& file) {
  try {
    return YAML::LoadFile(file);
  } catch (const YAML::BadFile&) {
    std::error_code ec;
    if (!std::filesystem::exists(file, ec)) throw InputError(file, "", "no such file");
    throw InputError(file, "", "cannot open the file (is it readable?)");
  } catch (const YAML::ParserException& e) {
    throw InputError(file, "", fmt::format("YAML syntax error: {}", e.msg), e.mark.line + 1);
  }
}

YAML::Node YamlMap::LoadString(const std::string& text, const std::string& file) {
  try {
    return YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw InputError(file, "", fmt::format("YAML syntax error: {}", e.msg), e.mark.line + 1);
  }
}

bool YamlMap::Has(const std::string& key) const {
  return node_[key].IsDefined() && !node_[key].IsNull();
}

YAML::Node YamlMap::Lookup(const std::string& key) const {
  used_.insert(key);
  return node_[key];
}

InputError YamlMap::MissingError(const std::string& key, const std::string& what) const {
  std::vector<std::string> unknown;
  std::vector<int> lines;  // of each unknown key itself, as Finish() reports an unknown key
  auto digitless = [](std::string s) {
    s.erase(std::remove_if(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; }),
            s.end());
    return s;
  };
  // Short keys are siblings more often than typos of each other (fx and fy, cx and cy).
  constexpr size_t kShortest = 4;
  for (auto it = node_.begin(); it != node_.end() && key.size() >= kShortest; ++it) {
    if (!it->first.IsScalar()) continue;
    const std::string& k = it->first.Scalar();
    // Keys that differ in digits only (k1, k2; lamp0, lamp1) are siblings, not typos.
    if (!used_.count(k) && digitless(k) != digitless(key)) {
      unknown.push_back(k);
      lines.push_back(LineOf(it->first));
    }
  }
  if (const std::optional<std::string> typo = Nearest(key, unknown))
    return InputError(file_, KeyPath(*typo),
                      fmt::format("unknown key; did you mean \"{}\"? ({}: {})", key, key, what),
                      lines[std::find(unknown.begin(), unknown.end(), *typo) - unknown.begin()]);
  return InputError(file_, KeyPath(key), what, line());
}

InputError YamlMap::ErrorAt(const std::string& key, const std::string& expected) const {
  const YAML::Node n = node_[key];
  return InputError(file_, KeyPath(key), expected, n.IsDefined() ? LineOf(n) : line());
}

template <typename T>
T YamlMap::Get(const std::string& key, Check check) {
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined() || n.IsNull()) throw MissingError(key, "required key is missing");
  return ConvertScalar<T>(n, file_, KeyPath(key), check);
}

template <typename T>
T YamlMap::Get(const std::string& key, const T& fallback, Check check) {
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined() || n.IsNull()) return fallback;
  return ConvertScalar<T>(n, file_, KeyPath(key), check);
}

template <typename T>
std::vector<T> YamlMap::GetList(const std::string& key, Check check) {
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined() || n.IsNull()) throw MissingError(key, "required key is missing");
  if (!n.IsSequence()) throw ErrorAt(key, fmt::format("expected a list, got {}", Shown(n)));
  std::vector<T> out;
  for (size_t i = 0; i < n.size(); ++i)
    out.push_back(ConvertScalar<T>(n[i], file_, fmt::format("{}[{}]", KeyPath(key), i), check));
  return out;
}

std::vector<double> YamlMap::GetVector(const std::string& key, size_t size) {
  std::vector<double> v = GetList<double>(key);
  if (v.size() != size)
    throw ErrorAt(key, fmt::format("expected a list of {} numbers, got {}", size, v.size()));
  return v;
}

YamlMap YamlMap::Map(const std::string& key) {
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined() || n.IsNull()) throw MissingError(key, "required section is missing");
  return YamlMap(n, file_, KeyPath(key));
}

std::optional<YamlMap> YamlMap::OptionalMap(const std::string& key) {
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined() || n.IsNull()) return std::nullopt;
  return YamlMap(n, file_, KeyPath(key));
}

std::vector<YamlMap> YamlMap::MapList(const std::string& key) {
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined() || n.IsNull()) throw MissingError(key, "required list is missing");
  if (!n.IsSequence()) throw ErrorAt(key, fmt::format("expected a list, got {}", Shown(n)));
  std::vector<YamlMap> out;
  for (size_t i = 0; i < n.size(); ++i)
    out.emplace_back(n[i], file_, fmt::format("{}[{}]", KeyPath(key), i));
  return out;
}

YAML::Node YamlMap::Raw(const std::string& key) { return Lookup(key); }

void YamlMap::Finish() const {
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    // Found by the warp fuzzer: a complex key ("? - a") is a map or list, not a name.
    if (!it->first.IsScalar())
      throw InputError(file_, path_.empty() ? "<key>" : path_ + ".<key>",
                       "expected a plain key name, got a " +
                           std::string(it->first.IsMap() ? "mapping" : "list or null"),
                       LineOf(it->first));
    const std::string k = it->first.Scalar();
    if (!used_.count(k)) {
      std::string known;
      for (const auto& u : used_) known += (known.empty() ? "" : ", ") + u;
      const std::vector<std::string> names(used_.begin(), used_.end());
      throw InputError(
          file_, KeyPath(k),
          fmt::format("unknown key{} (known keys here: {})", DidYouMean(k, names, true), known),
          LineOf(it->first));
    }
  }
}

template bool YamlMap::Get<bool>(const std::string&, Check);
template int YamlMap::Get<int>(const std::string&, Check);
template int64_t YamlMap::Get<int64_t>(const std::string&, Check);
template uint64_t YamlMap::Get<uint64_t>(const std::string&, Check);
template double YamlMap::Get<double>(const std::string&, Check);
template std::string YamlMap::Get<std::string>(const std::string&, Check);
template bool YamlMap::Get<bool>(const std::string&, const bool&, Check);
template int YamlMap::Get<int>(const std::string&, const int&, Check);
template int64_t YamlMap::Get<int64_t>(const std::string&, const int64_t&, Check);
template uint64_t YamlMap::Get<uint64_t>(const std::string&, const uint64_t&, Check);
template double YamlMap::Get<double>(const std::string&, const double&, Check);
template std::string YamlMap::Get<std::string>(const std::string&, const std::string&, Check);
template std::vector<double> YamlMap::GetList<double>(const std::string&, Check);
template std::vector<int> YamlMap::GetList<int>(const std::string&, Check);
template std::vector<std::string> YamlMap::GetList<std::string>(const std::string&, Check);

}  // namespace srf
