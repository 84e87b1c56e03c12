// The simulated world of the robot: a SCOUT MINI on flat ground in front of a vertical planar wall
// that carries a multispectral scene, seen by a camera mounted on the base (control/base_servo's
// camera_on_base). The world frame is the desired base pose (REP-103: x forward, y left, z up); the
// wall faces the desired camera fronto-parallel at wall_distance. Used by the in-process simulation
// of `msvs run` and by msvs-scout-emu, which renders from its true pose into the camera ring.
#pragma once

#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "msvs/drivers/sim_camera.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

struct WallWorldConfig {
  std::string scene = "vehicle";
  std::uint64_t seed = 1;
  int texture_size = 512;
  double wall_distance_m = 1.0;
  double wall_width_m = 2.5;
  double wall_height_m = 2.0;
  Intrinsics cam;
  Pose bMc = Pose::Identity();
  NoiseSpec noise;
  Illumination illum;  // the light at the start (set_illumination changes it)
};

// Base pose on the ground (world frame).
struct BasePose2 {
  double x = 0, y = 0, yaw = 0;
};

class WallWorld {
 public:
  static Result<std::unique_ptr<WallWorld>> create(const WallWorldConfig& cfg);
  // Camera pose (cMo) of a base pose.
  [[nodiscard]] Pose camera_pose(const BasePose2& b) const;
  // Every band as the camera on the base sees it (noise included), and the valid-pixel mask;
  // `exposure`: the camera's exposure time x gain relative to the configured one (auto-exposure).
  void render(const BasePose2& b, Cube& out, Mask& valid, double exposure = 1.0);
  // The light from the next render on (any thread; render is the camera thread's).
  void set_illumination(const Illumination& il);
  [[nodiscard]] const WallWorldConfig& config() const { return cfg_; }

 private:
  explicit WallWorld(const WallWorldConfig& cfg) : cfg_(cfg) {}
  WallWorldConfig cfg_;
  PlanarTarget target_;
  Pose wMo_ = Pose::Identity();
  std::unique_ptr<SimCamera> cam_;
  std::mutex m_;  // pending_
  std::optional<Illumination> pending_;
  Illumination light_;     // the scene's light (the camera's exposure apart)
  double exposure_ = 1.0;  // the camera's relative exposure the SimCamera renders with
};

}  // namespace msvs
