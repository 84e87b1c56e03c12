#include "registration_bench.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <vector>

#include "msvs/control/registration.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/fusion/fusion.hpp"
#include "msvs/fusion/gradient.hpp"

namespace msvs::bench {

int run_registration_bench(const RegistrationBenchOptions& o) {
  // The default scenario: a 0.8 m plane 0.8 m ahead, 40 degrees of view (px = 700 at 512 px).
  const double k = o.size / 512.0;
  const Intrinsics cam{700 * k, 700 * k, (o.size - 1) / 2.0, (o.size - 1) / 2.0, o.size, o.size};
  auto tex = generate_scene({"vehicle", 1, 1536, 3});
  if (!tex) {
    std::fprintf(stderr, "msvs-bench registration: %s\n", tex.error().message.c_str());
    return 2;
  }
  const PlanarTarget target{std::move(tex.value()), 2.4, 2.4};
  const Pose cdMo = make_pose({0, 0, 0.8}, {0, 0, 0});
  const PlaneDepth plane{{0, 0, 1}, 0.8};
  MeanFusion fuse;
  auto view = [&](const Pose& cdMc, Image& smooth, Mask& valid) {
    SimCamera c(cam, &target);
    c.set_pose(cdMc.inverse() * cdMo);
    Cube cube;
    c.render(cube, valid);
    Image img, tmp;
    (void)fuse.fuse(cube, img);
    gaussian_blur(img.view(), 1.0F, smooth, tmp);  // the control image, as the law gets it
  };
  Image ref, cur;
  Mask rv, cv;
  view(Pose::Identity(), ref, rv);
  // As the servo phases configure it: aligned down to the pyramid level about 128 pixels wide.
  AlignConfig ac;
  for (int side = o.size; side / 2 >= 128; side /= 2) ++ac.finest_level;
  GlobalRegistrar reg;
  if (!reg.configure({}, ac).ok() || !reg.set_reference(ref.view(), &rv).ok()) return 3;
  reg.set_plane(cam, plane);
  const std::vector<std::array<double, 6>> starts = {
      {0, 0, -0.4, 0, 0, 15}, {0, 0, -0.4, 0, 0, 90},        {0, 0, -0.4, 0, 0, 150},
      {0, 0, 0.3, 0, 0, -40}, {0.1, -0.05, -0.3, 8, -6, 70},  // tilted and shifted: the fallback search runs
  };
  std::printf("registration at %dx%d (single thread), median of %d\n", o.size, o.size, o.reps);
  std::ofstream js;
  if (!o.json.empty()) js.open(o.json);
  if (js) js << "{\"size\": " << o.size << ", \"starts\": [";
  for (std::size_t s = 0; s < starts.size(); ++s) {
    const auto& a = starts[s];
    const Pose cdMc = make_pose({a[0], a[1], a[2]}, {deg2rad(a[3]), deg2rad(a[4]), deg2rad(a[5])});
    view(cdMc, cur, cv);
    std::vector<double> ms;
    RegistrationResult r;
    for (int i = 0; i < o.reps; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      if (!reg.register_image(cur.view(), &cv, r).ok()) return 3;
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    std::sort(ms.begin(), ms.end());
    const auto p = pose_from_homography(r.best.H, cam, plane);
    const Pose err = p ? p.value() * cdMc : Pose::Identity();
    std::printf(
        "  start (%.2f %.2f %.2f m, %.0f %.0f %.0f deg): %6.2f ms (min %.2f), %s%s, %d hypotheses, "
        "error %.1f mm %.2f deg\n",
        a[0], a[1], a[2], a[3], a[4], a[5], ms[ms.size() / 2], ms.front(), r.accepted ? "accepted" : "refused",
        r.searched ? " after the search" : "", r.hypotheses, 1000 * translation_error(err), rotation_error_deg(err));
    if (js)
      js << (s ? ", " : "") << "{\"init\": [" << a[0] << ", " << a[1] << ", " << a[2] << ", " << a[3] << ", " << a[4]
         << ", " << a[5] << "], \"ms\": " << ms[ms.size() / 2] << ", \"accepted\": " << (r.accepted ? "true" : "false")
         << ", \"searched\": " << (r.searched ? "true" : "false") << "}";
  }
  if (js) js << "]}\n";
  return 0;
}

}  // namespace msvs::bench
