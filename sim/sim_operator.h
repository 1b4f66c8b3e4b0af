#pragma once
// The simulator's operator (hw/operator.h): placing something on the table is a change of the
// shared world state, which the simulated cameras render.

#include <memory>

#include "hw/operator.h"
#include "sim/world_state.h"

namespace srf::sim {

class SimOperator : public hw::Operator {
 public:
  explicit SimOperator(std::shared_ptr<WorldState> state) : state_(std::move(state)) {}
  void Place(hw::TableContent content) override {
    state_->Update([&](WorldSnapshot& s) { s.content = content; });
  }

 private:
  std::shared_ptr<WorldState> state_;
};

}  // namespace srf::sim
