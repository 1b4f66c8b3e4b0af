#include "core/shard.h"

#include <cstdlib>

#include <fmt/format.h>

#include "core/error.h"

namespace srf {

std::vector<int> Shard::Items(int first, int end) const {
  std::vector<int> out;
  for (int i = first; i < end; ++i)
    if (i % count == index) out.push_back(i);
  return out;
}

std::string Shard::Name() const { return fmt::format("{}/{}", index, count); }

namespace {

// A whole decimal integer, or false.
bool ParseInt(const std::string& s, int* out) {
  if (s.empty() || s.size() > 9) return false;
  int v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  *out = v;
  return true;
}

}  // namespace

Shard ParseShard(const std::string& text, const std::string& flag,
                 const std::function<const char*(const char*)>& getenv) {
  Shard s;
  if (text == "slurm") {
    auto env = [&](const char* name) -> std::string {
      const char* v = getenv ? getenv(name) : std::getenv(name);
      return v ? v : "";
    };
    const std::string id = env("SLURM_ARRAY_TASK_ID"), count = env("SLURM_ARRAY_TASK_COUNT"),
                      min = env("SLURM_ARRAY_TASK_MIN");
    int task = 0, first = 0;
    if (!ParseInt(id, &task) || !ParseInt(count, &s.count) ||
        (!min.empty() && !ParseInt(min, &first)))
      throw InputError("<environment>", "SLURM_ARRAY_TASK_ID",
                       fmt::format("{} slurm inside a Slurm array task (SLURM_ARRAY_TASK_ID and "
                                   "SLURM_ARRAY_TASK_COUNT set), got ID \"{}\" COUNT \"{}\"",
                                   flag, id, count));
    s.index = task - first;
    if (s.count < 1 || s.index < 0 || s.index >= s.count)
      throw InputError("<environment>", "SLURM_ARRAY_TASK_ID",
                       fmt::format("an array of consecutive task ids (--array=0-{}), got task {} "
                                   "of {} from {}",
                                   s.count - 1, task, s.count, first));
    return s;
  }
  const size_t at = text.find('/');
  if (at == std::string::npos || !ParseInt(text.substr(0, at), &s.index) ||
      !ParseInt(text.substr(at + 1), &s.count) || s.count < 1 || s.index >= s.count)
    throw InputError("<flags>", flag,
                     fmt::format(R"(I/N with 0 <= I < N, or "slurm", got "{}")", text));
  return s;
}

}  // namespace srf
