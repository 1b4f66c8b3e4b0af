#pragma once
// A shard of a job: index I of N (0 <= I < N). The heavy per-frame and per-view work of `srf
// render` and `srf build` is split into N shards that can run as separate processes on separate
// machines sharing the scan folder (docs/CLUSTER.md); shard I takes the items i with i % N == I.
//
//   Shard s = ParseShard("2/4");          // or "slurm": from a Slurm array task's environment
//   for (int i : s.Items(0, views)) ...
//
// "slurm" reads SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT (and SLURM_ARRAY_TASK_MIN, so
// that an array 1-4 is shards 0..3 of 4), which Slurm sets in every task of a job array.

#include <functional>
#include <string>
#include <vector>

namespace srf {

struct Shard {
  int index = 0, count = 1;
  bool whole() const { return count == 1; }
  // [first, end) ∩ {i : i % count == index}.
  std::vector<int> Items(int first, int end) const;
  std::string Name() const;  // "2/4"
};

// Parses "I/N" or "slurm" (flag names the flag in the InputError). `getenv` is injectable for
// tests; by default the process environment.
Shard ParseShard(const std::string& text, const std::string& flag,
                 const std::function<const char*(const char*)>& getenv = {});

}  // namespace srf
