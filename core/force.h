#pragma once
// Whether a stage entry runs when its record in scan.json says it is up to date
// (ScanFolder::IsUpToDate: same options, inputs and tool version, outputs intact).

namespace srf {

enum class Force {
  kIfStale,  // run only when the stage is not up to date
  kAlways,   // run even when it is (`--force`, or an earlier stage of the chain ran)
};

inline Force ForceIf(bool always) { return always ? Force::kAlways : Force::kIfStale; }

}  // namespace srf
