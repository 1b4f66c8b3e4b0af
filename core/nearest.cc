#include "core/nearest.h"

#include <algorithm>
#include <numeric>

#include <fmt/format.h>

namespace srf {

size_t EditDistance(std::string_view a, std::string_view b) {
  // One row of the dynamic programme at a time: row[j] is the distance of a[0, i) to b[0, j).
  std::vector<size_t> row(b.size() + 1);
  std::iota(row.begin(), row.end(), size_t{0});
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] != b[j - 1])});
      diagonal = above;
    }
  }
  return row[b.size()];
}

std::optional<std::string> Nearest(std::string_view word,
                                   const std::vector<std::string>& candidates) {
  const size_t limit = std::max<size_t>(1, word.size() / 3);
  std::optional<std::string> best;
  size_t best_distance = limit + 1;
  for (const std::string& c : candidates) {
    const size_t d = EditDistance(word, c);
    if (d > 0 && d < best_distance) {
      best = c;
      best_distance = d;
    }
  }
  return best;
}

std::string DidYouMean(std::string_view word, const std::vector<std::string>& candidates,
                       bool quote) {
  const std::optional<std::string> n = Nearest(word, candidates);
  if (!n) return "";
  return quote ? fmt::format("; did you mean \"{}\"?", *n) : fmt::format("; did you mean {}?", *n);
}

}  // namespace srf
