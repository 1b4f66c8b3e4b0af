// Fuzzes srf view's request parser (view/view_state.h): the socket's render messages and the
// states of /api/still and /api/key, checked against a scene of two seconds and two warp layers,
// and the query parser of request targets. The first byte picks the reader. An accepted state
// must be inside the limits the parser promises.
#include <cmath>

#include "tests/fuzz/fuzz_input.h"
#include "view/view_state.h"

namespace {

void CheckInside(const srf::view::ViewState& s) {
  using namespace srf::view;
  const bool ok = std::isfinite(s.time_s) && s.time_s >= 0 && s.time_s <= 2 &&
                  s.width >= kMinSide && s.width <= kMaxSide && s.height >= kMinSide &&
                  s.height <= kMaxSide && s.warp_amounts.size() == 2 &&
                  (!s.lights || s.lights->size() <= size_t(kMaxLights)) && s.k_views >= 0 &&
                  s.k_views <= kMaxK && s.k_lamps >= 0 && s.k_lamps <= kMaxK;
  if (!ok) std::abort();
  for (double a : s.warp_amounts)
    if (!(std::abs(a) <= kMaxAmount)) std::abort();
  if (s.lights)
    for (const ViewLight& l : *s.lights)
      if (!l.position_m.allFinite() || !(l.intensity >= 0 && l.intensity <= kMaxIntensity))
        std::abort();
  if (s.camera && (!(s.camera->fov_deg >= 1 && s.camera->fov_deg <= 150) ||
                   (s.camera->look_at_m - s.camera->eye_m).norm() < 1e-3))
    std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace srf::view;
  if (size == 0) return 0;
  const std::string_view text(srf::fuzz::AsText(data + 1, size - 1));
  ViewLimits limits;
  limits.duration_s = 2;
  limits.warp_layers = 2;
  limits.environments = {"none", "sky", "studio", "sunset"};
  limits.presets = {"fast", "balanced", "best"};
  limits.modes = {"color", "stretch", "view_field", "lamp_field"};
  ViewState base;
  base.width = 256;
  base.height = 256;
  base.warp_amounts = {1, 1};
  srf::fuzz::Parse([&] {
    switch (data[0] % 3) {
      case 0: {
        std::optional<int64_t> seq;
        CheckInside(ParseRenderRequest(text, base, limits, &seq).state);
        break;
      }
      case 1:
        CheckInside(ParseViewState(text, base, limits));
        break;
      default:
        if (auto v = QueryParameter(text, "token")) TokenMatches(*v, "0123456789abcdef");
        TargetPath(text);
        break;
    }
  });
  return 0;
}
