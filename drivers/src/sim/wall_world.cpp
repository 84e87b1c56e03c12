#include "msvs/drivers/wall_world.hpp"

#include "msvs/drivers/scene.hpp"

namespace msvs {

Result<std::unique_ptr<WallWorld>> WallWorld::create(const WallWorldConfig& cfg) {
  if (!(cfg.wall_distance_m > 0)) return bad_input("world: wall_distance_m must be > 0");
  auto tex = generate_scene({cfg.scene, cfg.seed, cfg.texture_size});
  if (!tex) return tex.error();
  std::unique_ptr<WallWorld> w(new WallWorld(cfg));
  w->target_ = {std::move(tex.value()), cfg.wall_width_m, cfg.wall_height_m};
  // The object frame is the desired camera frame moved wall_distance along its optical axis.
  w->wMo_ = cfg.bMc * make_pose({0, 0, cfg.wall_distance_m}, {0, 0, 0});
  w->cam_ = std::make_unique<SimCamera>(cfg.cam, &w->target_);
  w->cam_->set_noise(cfg.noise);
  w->light_ = cfg.illum;
  w->cam_->set_illumination(cfg.illum);
  return w;
}

Pose WallWorld::camera_pose(const BasePose2& b) const {
  const Pose wMb = make_pose({b.x, b.y, 0}, {0, 0, b.yaw});
  return (wMb * cfg_.bMc).inverse() * wMo_;
}

void WallWorld::set_illumination(const Illumination& il) {
  std::lock_guard<std::mutex> l(m_);
  pending_ = il;
}

void WallWorld::render(const BasePose2& b, Cube& out, Mask& valid, double exposure) {
  bool relit = exposure != exposure_;
  {
    std::lock_guard<std::mutex> l(m_);
    if (pending_) {
      light_ = *pending_;
      relit = true;
    }
    pending_.reset();
  }
  if (relit) {  // the camera's exposure scales the light before the noise and the clipping
    Illumination il = light_;
    il.exposure *= exposure;
    cam_->set_illumination(il);
    exposure_ = exposure;
  }
  cam_->set_pose(camera_pose(b));
  cam_->render(out, valid);
}

}  // namespace msvs
