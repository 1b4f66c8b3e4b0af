#pragma once
// The names of an enum's values, listed once beside the enum and used wherever the enum meets
// text: parsing (config files, flags, JSON), help text and the JSON written back.
//
//   enum class BracketMode { kFixed, kAdaptive };
//   inline constexpr EnumName<BracketMode> kBracketModeNames[] = {
//       {BracketMode::kFixed, "fixed", "the exposures of exposures_us"},
//       {BracketMode::kAdaptive, "adaptive"}};
//   constexpr std::span<const EnumName<BracketMode>> NamesOf(BracketMode) {
//     return kBracketModeNames;
//   }
//
// NamesOf is found by argument-dependent lookup, so it sits in the enum's namespace. Then
//   NameOf(BracketMode::kFixed)          "fixed"
//   ParseName("adaptive", &mode)         true, mode = kAdaptive; false for an unknown name
//   NameList<BracketMode>()              "fixed or adaptive"
//   Names<BracketMode>()                 {"fixed", "adaptive"}
//   NameHelp<BracketMode>()              "fixed (the exposures of exposures_us) or adaptive"
//   EnumFromName<BracketMode>(text, file, field)   the value, or InputError naming the names
// Options structs (core/options.h) take such enums as fields.

#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "core/error.h"
#include "core/nearest.h"

namespace srf {

template <typename E>
struct EnumName {
  E value;
  const char* name;
  const char* help = nullptr;  // what the value means, for help text; may be null
};

template <typename E>
concept NamedEnum = std::is_enum_v<E> && requires(E e) {
  NamesOf(e);
};

// The name of a value; "?" for a value outside the table (a cast integer).
template <NamedEnum E>
const char* NameOf(E value) {
  for (const EnumName<E>& n : NamesOf(E{}))
    if (n.value == value) return n.name;
  return "?";
}

template <NamedEnum E>
bool ParseName(std::string_view text, E* value) {
  for (const EnumName<E>& n : NamesOf(E{}))
    if (text == n.name) {
      *value = n.value;
      return true;
    }
  return false;
}

namespace internal {
template <NamedEnum E>
std::string JoinNames(bool with_help, std::string_view sep, std::string_view last) {
  const std::span<const EnumName<E>> names = NamesOf(E{});
  std::string s;
  for (size_t i = 0; i < names.size(); ++i) {
    if (i > 0) s += i + 1 == names.size() ? last : sep;
    s += names[i].name;
    if (with_help && names[i].help) s += std::string(" (") + names[i].help + ")";
  }
  return s;
}
}  // namespace internal

// Every name, in the table's order (e.g. for CLI11's IsMember).
template <NamedEnum E>
std::vector<std::string> Names() {
  std::vector<std::string> names;
  for (const EnumName<E>& n : NamesOf(E{})) names.emplace_back(n.name);
  return names;
}

// "a, b or c"; NameList<E>("|", "|"): "a|b|c".
template <NamedEnum E>
std::string NameList(std::string_view last = " or ", std::string_view sep = ", ") {
  return internal::JoinNames<E>(false, sep, last);
}

// "a (what a means), b or c": the list with each value's help.
template <NamedEnum E>
std::string NameHelp() {
  return internal::JoinNames<E>(true, ", ", " or ");
}

// The value named `text`; InputError(file, field, "expected a, b or c, got ...") otherwise, with
// the nearest name when `text` looks like a typo of one.
template <NamedEnum E>
E EnumFromName(std::string_view text, const std::string& file, const std::string& field,
               int line = 0) {
  E value{};
  if (!ParseName(text, &value))
    throw InputError(file, field,
                     "expected " + NameList<E>() + ", got \"" + std::string(text) + "\"" +
                         DidYouMean(text, Names<E>(), true),
                     line);
  return value;
}

}  // namespace srf
