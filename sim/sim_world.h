#pragma once
// The simulated rig's renderer: a scene on the turntable seen by the true rig (sim_config.h).
// It answers "what radiance does camera c see now", for the world state the simulated devices
// share (world_state.h): table angle, arm angle, lamps on, backlight, object present. Primary
// hits are cached per (camera, table angle), so the lamps of one view only cost re-shading.
//
//   radiance = sum over lamps on of ShadeLamp(lamp position)   (the object)
//            + backdrop (or backlight plate) radiance x (1 - alpha)

#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "core/image.h"
#include "core/rig.h"
#include "sim/scene.h"
#include "sim/sensor.h"
#include "sim/sim_config.h"
#include "sim/tracer.h"
#include "sim/world_state.h"

namespace srf::sim {

class SimWorld {
 public:
  // `cache_views`: how many traced views to keep (0: two per camera).
  SimWorld(Rig nominal_rig, SimConfig config, Scene scene, int cache_views = 0);
  // From a rig file's sim section; `scene_override` replaces sim.scene when not empty.
  static std::unique_ptr<SimWorld> FromRig(const Rig& rig, const std::string& scene_override = {});

  const Rig& nominal_rig() const { return nominal_; }
  const Rig& true_rig() const { return true_; }
  const Scene& scene() const { return *scene_; }
  const SimConfig& config() const { return config_; }
  const Tracer& tracer() const { return *tracer_; }
  // The sensor of camera c (its bit depth and pixel format's container).
  Sensor MakeSensor(int camera) const;

  // Primary hits of camera c with the table at table_deg (cached, shared).
  std::shared_ptr<const ViewGeometry> View(int camera, double table_deg);
  // Linear RGB radiance camera c sees in world state s; alpha (optional) gets the object mask.
  Image Render(int camera, const WorldSnapshot& s, Image* alpha = nullptr);
  // View (camera, table step) under lamp direction j = arm_position * lamps + lamp, or every lamp
  // off for j < 0.
  Image RenderView(int camera, int step, int lamp_direction, bool backlight = false,
                   Image* alpha = nullptr);
  // The world state of view (camera, table step) under lamp direction j (or none for j < 0);
  // InputError naming --view or --lamp when out of range.
  WorldSnapshot ViewSnapshot(int camera, int step, int lamp_direction,
                             bool backlight = false) const;
  // True lamp position in acq for lamp `lamp` with the arm at arm_deg and the table at table_deg.
  Eigen::Vector3d LampInAcq(int lamp, double arm_deg, double table_deg) const;
  // True cam_from_acq of camera c with the table at table_deg.
  Rigid3d CamFromAcq(int camera, double table_deg) const;

 private:
  Rig nominal_, true_;
  SimConfig config_;
  std::unique_ptr<Scene> scene_;  // stable address: the tracer keeps a reference
  std::unique_ptr<Tracer> tracer_;
  std::mutex mu_;
  size_t capacity_;
  struct Entry {
    int camera;
    double table_deg;
    std::shared_ptr<const ViewGeometry> view;
  };
  std::list<Entry> cache_;  // most recently used first
};

}  // namespace srf::sim
