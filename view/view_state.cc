#include "view/view_state.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <fmt/format.h>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "core/error.h"

namespace srf::view {
namespace {

using nlohmann::json;

// What the client sent, shortened for a message (never more than 40 characters of it).
std::string Shown(const json& j) {
  std::string s = j.dump(-1, ' ', true, json::error_handler_t::replace);
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

[[noreturn]] void Fail(const std::string& file, const std::string& path,
                       const std::string& expected, const json& got) {
  throw InputError(file, path, fmt::format("{}, got {}", expected, Shown(got)));
}

// Reads the fields of one JSON object; every key must be read by one of the getters, so
// Finish() names the first key nobody asked for.
class Fields {
 public:
  Fields(const json& j, std::string file, std::string path)
      : j_(j), file_(std::move(file)), path_(std::move(path)) {
    if (!j.is_object()) Fail(file_, path_, "an object", j);
  }
  const json* Find(const char* key) {
    known_.push_back(key);
    const auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  std::string Path(const char* key) const { return path_.empty() ? key : path_ + "." + key; }
  const std::string& file() const { return file_; }
  void Finish() const {
    for (const auto& [key, value] : j_.items())
      if (std::find(known_.begin(), known_.end(), key) == known_.end())
        throw InputError(file_, path_.empty() ? key : path_ + "." + key,
                         fmt::format("no such key (known: {})", fmt::join(known_, ", ")));
  }

 private:
  const json& j_;
  std::string file_, path_;
  std::vector<std::string> known_;
};

double Number(const json& j, const std::string& file, const std::string& path, double lo,
              double hi) {
  if (!j.is_number() || !std::isfinite(j.get<double>()) || j.get<double>() < lo ||
      j.get<double>() > hi)
    Fail(file, path, fmt::format("a number in [{}, {}]", lo, hi), j);
  return j.get<double>();
}

int Integer(const json& j, const std::string& file, const std::string& path, int lo, int hi) {
  if (!j.is_number_integer() || (j.is_number_unsigned() && j.get<uint64_t>() > uint64_t(hi)) ||
      j.get<int64_t>() < lo || j.get<int64_t>() > hi)
    Fail(file, path, fmt::format("an integer in [{}, {}]", lo, hi), j);
  return int(j.get<int64_t>());
}

Eigen::Vector3d Vector(const json& j, const std::string& file, const std::string& path, double lo,
                       double hi) {
  if (!j.is_array() || j.size() != 3)
    Fail(file, path, fmt::format("3 numbers in [{}, {}]", lo, hi), j);
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v[i] = Number(j[i], file, fmt::format("{}[{}]", path, i), lo, hi);
  return v;
}

std::string OneOf(const json& j, const std::string& file, const std::string& path,
                  const std::vector<std::string>& names) {
  const std::string expected = fmt::format("one of {}", fmt::join(names, ", "));
  if (!j.is_string()) Fail(file, path, expected, j);
  const std::string& s = j.get_ref<const std::string&>();
  if (std::find(names.begin(), names.end(), s) == names.end()) Fail(file, path, expected, j);
  return s;
}

ViewCamera ParseCamera(const json& j, const std::string& file, const std::string& path) {
  Fields f(j, file, path);
  ViewCamera c;
  const double m = kMaxCoordinate_m;
  const json* eye = f.Find("eye_m");
  const json* at = f.Find("look_at_m");
  const json* up = f.Find("up");
  const json* fov = f.Find("fov_deg");
  f.Finish();
  if (!eye || !at || !up || !fov)
    throw InputError(file, path, "an object with eye_m, look_at_m, up and fov_deg");
  c.eye_m = Vector(*eye, file, f.Path("eye_m"), -m, m);
  c.look_at_m = Vector(*at, file, f.Path("look_at_m"), -m, m);
  c.up = Vector(*up, file, f.Path("up"), -m, m);
  c.fov_deg = Number(*fov, file, f.Path("fov_deg"), 1, 150);
  const Eigen::Vector3d forward = c.look_at_m - c.eye_m;
  if (forward.norm() < 1e-3)
    throw InputError(file, f.Path("look_at_m"), "a point at least 1 mm from eye_m");
  if (c.up.norm() < 1e-9 || forward.normalized().cross(c.up.normalized()).norm() < 1e-6)
    throw InputError(file, f.Path("up"), "a direction not parallel to look_at_m - eye_m");
  return c;
}

ViewLight ParseLight(const json& j, const std::string& file, const std::string& path) {
  Fields f(j, file, path);
  ViewLight l;
  if (const json* v = f.Find("position_m"))
    l.position_m = Vector(*v, file, f.Path("position_m"), -kMaxCoordinate_m, kMaxCoordinate_m);
  if (const json* v = f.Find("color")) l.color = Vector(*v, file, f.Path("color"), 0, kMaxColor);
  if (const json* v = f.Find("intensity"))
    l.intensity = Number(*v, file, f.Path("intensity"), 0, kMaxIntensity);
  f.Finish();
  return l;
}

void ParseStateFields(const json& j, const std::string& file, const std::string& path,
                      const ViewLimits& limits, ViewState* s) {
  Fields f(j, file, path);
  if (const json* v = f.Find("time_s"))
    s->time_s = Number(*v, file, f.Path("time_s"), 0, limits.duration_s);
  if (const json* v = f.Find("width"))
    s->width = Integer(*v, file, f.Path("width"), kMinSide, kMaxSide);
  if (const json* v = f.Find("height"))
    s->height = Integer(*v, file, f.Path("height"), kMinSide, kMaxSide);
  if (const json* v = f.Find("camera")) {
    if (v->is_null())
      s->camera.reset();
    else
      s->camera = ParseCamera(*v, file, f.Path("camera"));
  }
  if (const json* v = f.Find("lights")) {
    if (v->is_null()) {
      s->lights.reset();
    } else {
      if (!v->is_array() || v->size() > size_t(kMaxLights))
        Fail(file, f.Path("lights"), fmt::format("null or a list of at most {} lights", kMaxLights),
             *v);
      std::vector<ViewLight> lights;
      for (size_t i = 0; i < v->size(); ++i)
        lights.push_back(ParseLight((*v)[i], file, fmt::format("{}[{}]", f.Path("lights"), i)));
      s->lights = std::move(lights);
    }
  }
  if (const json* v = f.Find("environment")) {
    Fields e(*v, file, f.Path("environment"));
    if (const json* n = e.Find("name"))
      s->environment.name = OneOf(*n, file, e.Path("name"), limits.environments);
    if (const json* n = e.Find("rotation_deg"))
      s->environment.rotation_deg = Number(*n, file, e.Path("rotation_deg"), -360, 360);
    if (const json* n = e.Find("intensity"))
      s->environment.intensity = Number(*n, file, e.Path("intensity"), 0, kMaxIntensity);
    e.Finish();
  }
  if (const json* v = f.Find("warp_amounts")) {
    if (!v->is_array() || v->size() != size_t(limits.warp_layers))
      Fail(file, f.Path("warp_amounts"),
           fmt::format("a list of {} numbers in [{}, {}], one per warp layer", limits.warp_layers,
                       -kMaxAmount, kMaxAmount),
           *v);
    std::vector<double> amounts;
    for (size_t i = 0; i < v->size(); ++i)
      amounts.push_back(Number((*v)[i], file, fmt::format("{}[{}]", f.Path("warp_amounts"), i),
                               -kMaxAmount, kMaxAmount));
    s->warp_amounts = std::move(amounts);
  }
  if (const json* v = f.Find("preset"))
    s->preset = OneOf(*v, file, f.Path("preset"), limits.presets);
  if (const json* v = f.Find("k_views"))
    s->k_views = Integer(*v, file, f.Path("k_views"), 0, kMaxK);
  if (const json* v = f.Find("k_lamps"))
    s->k_lamps = Integer(*v, file, f.Path("k_lamps"), 0, kMaxK);
  if (const json* v = f.Find("mode")) s->mode = OneOf(*v, file, f.Path("mode"), limits.modes);
  if (const json* v = f.Find("exposure"))
    s->exposure = Number(*v, file, f.Path("exposure"), -20, 20);
  f.Finish();
}

json Parse(std::string_view text, const std::string& file) {
  if (text.size() > kMaxMessageBytes)
    throw InputError(file, "",
                     fmt::format("at most {} bytes, got {}", kMaxMessageBytes, text.size()));
  json j = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) throw InputError(file, "", "a JSON object (the text is not valid JSON)");
  return j;
}

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

}  // namespace

ViewState ParseViewState(std::string_view text, const ViewState& base, const ViewLimits& limits) {
  const json j = Parse(text, "<state>");
  ViewState s = base;
  ParseStateFields(j, "<state>", "", limits, &s);
  return s;
}

RenderRequest ParseRenderRequest(std::string_view text, const ViewState& base,
                                 const ViewLimits& limits, std::optional<int64_t>* seq_out) {
  const std::string file = "<message>";
  const json j = Parse(text, file);
  RenderRequest r;
  r.state = base;
  if (j.is_object()) {
    const auto it = j.find("seq");
    if (seq_out && it != j.end() && it->is_number_integer() &&
        !(it->is_number_unsigned() && it->get<uint64_t>() > uint64_t(INT64_MAX)))
      *seq_out = it->get<int64_t>();
  }
  Fields f(j, file, "");
  const json* type = f.Find("type");
  const json* seq = f.Find("seq");
  const json* quality = f.Find("quality");
  const json* state = f.Find("state");
  f.Finish();
  if (!type || *type != "render") Fail(file, "type", "\"render\"", type ? *type : json());
  if (!seq || !seq->is_number_integer() ||
      (seq->is_number_unsigned() && seq->get<uint64_t>() > uint64_t(INT64_MAX)) ||
      seq->get<int64_t>() < 0)
    Fail(file, "seq", "a non-negative integer", seq ? *seq : json());
  r.seq = seq->get<int64_t>();
  if (quality) {
    const std::string q = OneOf(*quality, file, "quality", {"draft", "full"});
    r.quality = q == "draft" ? Quality::kDraft : Quality::kFull;
  }
  if (state) ParseStateFields(*state, file, "state", limits, &r.state);
  return r;
}

std::string ViewStateToJson(const ViewState& s) {
  json j = {{"time_s", s.time_s},
            {"width", s.width},
            {"height", s.height},
            {"camera", nullptr},
            {"lights", nullptr},
            {"environment",
             {{"name", s.environment.name},
              {"rotation_deg", s.environment.rotation_deg},
              {"intensity", s.environment.intensity}}},
            {"warp_amounts", s.warp_amounts},
            {"preset", s.preset},
            {"k_views", s.k_views},
            {"k_lamps", s.k_lamps},
            {"mode", s.mode},
            {"exposure", s.exposure}};
  if (s.camera)
    j["camera"] = {{"eye_m", Vec(s.camera->eye_m)},
                   {"look_at_m", Vec(s.camera->look_at_m)},
                   {"up", Vec(s.camera->up)},
                   {"fov_deg", s.camera->fov_deg}};
  if (s.lights) {
    j["lights"] = json::array();
    for (const ViewLight& l : *s.lights)
      j["lights"].push_back(
          {{"position_m", Vec(l.position_m)}, {"color", Vec(l.color)}, {"intensity", l.intensity}});
  }
  return j.dump();
}

std::array<int, 2> DraftSize(int width, int height) {
  const int side = std::max(width, height);
  if (side <= kDraftSide) return {width, height};
  const double s = double(kDraftSide) / side;
  return {std::max(kMinSide, int(std::lround(width * s))),
          std::max(kMinSide, int(std::lround(height * s)))};
}

std::string MakeToken() {
  std::random_device rd;  // /dev/urandom on Linux
  std::string t;
  for (int i = 0; i < 4; ++i) t += fmt::format("{:08x}", uint32_t(rd()));
  return t;
}

bool TokenMatches(std::string_view received, std::string_view token) {
  if (received.size() != token.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < token.size(); ++i) diff |= received[i] ^ token[i];
  return diff == 0;
}

std::optional<std::string_view> QueryParameter(std::string_view target, std::string_view key) {
  const size_t q = target.find('?');
  if (q == std::string_view::npos) return std::nullopt;
  std::string_view query = target.substr(q + 1);
  while (!query.empty()) {
    const size_t amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    const size_t eq = pair.find('=');
    if (pair.substr(0, eq) == key)
      return eq == std::string_view::npos ? std::string_view() : pair.substr(eq + 1);
    if (amp == std::string_view::npos) break;
    query = query.substr(amp + 1);
  }
  return std::nullopt;
}

std::string_view TargetPath(std::string_view target) { return target.substr(0, target.find('?')); }

}  // namespace srf::view
