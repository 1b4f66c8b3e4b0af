#pragma once
// A fast clock for simulated devices: time runs `speed` times faster than the wall clock.
//
// Why not a stepped virtual clock: the Tic driver has a keep-alive thread and a polling loop that
// both sleep. With a clock that jumps when slept on, two sleeping threads would each advance time
// (it would run away), and a discrete-event clock needs every thread registered with it. Scaling
// keeps the real threads and real sleeps, so the keep-alive, the polling and the simulated Tic's
// 1 s command timeout interact exactly as with real time, only `speed` times sooner. The price is
// that scheduling jitter is magnified by `speed`: at 20x a 5 ms hiccup is 100 ms of simulated time,
// well inside the 500 ms between the keep-alive period and the Tic's timeout. The simulated Tic
// itself is evaluated from Now() at every transfer (no simulation thread), so its state never
// depends on scheduling.

#include <memory>

#include "hw/clock.h"

namespace srf::sim {

std::shared_ptr<hw::Clock> ScaledClock(double speed);

}  // namespace srf::sim
