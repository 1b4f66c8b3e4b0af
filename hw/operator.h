#pragma once
// What stands on the turntable, and who changes it. A capture needs the table empty (background
// plates), the calibration target, the mirror sphere and the object, in the order of the plan. On a
// real rig a person swaps them when asked; in the simulator the world state changes.

#include <memory>
#include <string>

namespace srf::hw {

enum class TableContent { kObject, kEmpty, kTarget, kMirrorSphere };

inline const char* TableContentName(TableContent c) {
  switch (c) {
    case TableContent::kObject:
      return "object";
    case TableContent::kEmpty:
      return "empty";
    case TableContent::kTarget:
      return "target";
    case TableContent::kMirrorSphere:
      return "mirror_sphere";
  }
  return "?";
}

class Operator {
 public:
  virtual ~Operator() = default;
  // Returns once `content` stands on the table (a person confirmed it, or the simulator set it).
  virtual void Place(TableContent content) = 0;
};

// A person at the console: Place prints what to put on the table and waits for Enter on stdin.
// When stdin is not a terminal nobody can answer, so Place throws InputError naming --yes,
// unless assume_yes, which logs the request and goes on (the table is already set up, or a
// script handles it).
std::unique_ptr<Operator> MakeConsoleOperator(bool assume_yes);

}  // namespace srf::hw
