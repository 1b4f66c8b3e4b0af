#pragma once
// "Did you mean ...?" for names a user typed: a subcommand, a flag, a config key. One measure for
// all of them, the edit distance: insertions, deletions, substitutions of one byte and swaps of
// two neighbouring bytes, each one edit (the optimal string alignment distance).
//
//   Nearest("rendr", {"run", "render", "rig"})   "render"
//   Nearest("xyz", {"run", "render"})            nullopt: nothing close enough to be a typo
//   DidYouMean("--framez", flags)                "; did you mean --frames?" or ""

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace srf {

size_t EditDistance(std::string_view a, std::string_view b);

// The candidate nearest to `word` when it is within a third of the word's length (at least one
// edit), so that a typo is answered and an unrelated word is not; the first of equal ones.
std::optional<std::string> Nearest(std::string_view word,
                                   const std::vector<std::string>& candidates);

// "; did you mean X?" for the nearest candidate (quoted when `quote`), or "" when none is close.
std::string DidYouMean(std::string_view word, const std::vector<std::string>& candidates,
                       bool quote = false);

}  // namespace srf
