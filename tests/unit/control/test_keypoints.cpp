// Keypoints and the homography from their matches (control/keypoints.hpp): the DLT against a known
// homography, RANSAC against outliers, and detection + description + matching against a view whose
// warp is known (rotated, scaled, tilted, partly outside).
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>

#include "msvs/control/keypoints.hpp"

namespace msvs {
namespace {

Eigen::Matrix3d known_h() {
  Eigen::Matrix3d H;
  H << 0.8, -0.35, 40, 0.3, 0.75, -12, 4e-4, -2e-4, 1;
  return H;
}

Eigen::Vector2d apply(const Eigen::Matrix3d& H, const Eigen::Vector2d& p) {
  return (H * p.homogeneous()).hnormalized();
}

TEST(Keypoints, DltRecoversAKnownHomography) {
  const Eigen::Matrix3d H = known_h();
  std::vector<Eigen::Vector2d> src, dst;
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector2d p(20 + 17 * i % 150, 15 + 31 * i % 140);
    src.push_back(p);
    dst.push_back(apply(H, p));
  }
  Eigen::Matrix3d E;
  ASSERT_TRUE(homography_dlt(src, dst, E));
  EXPECT_LT((E - H).norm(), 1e-6 * H.norm());
  // Collinear points: no homography.
  std::vector<Eigen::Vector2d> line{{0, 0}, {1, 1}, {2, 2}, {3, 3}};
  EXPECT_FALSE(homography_dlt(line, line, E));
}

// A texture of blobs and edges, deterministic.
float texture(double x, double y) {
  double v = 0.5 + 0.2 * std::sin(x * 0.21) * std::cos(y * 0.17) + 0.15 * std::sin((x + 2 * y) * 0.053);
  for (int k = 0; k < 40; ++k) {
    const double cx = 23 + 97.0 * std::fmod(k * 0.618033988749, 1.0) * 2.5,
                 cy = 19 + 97.0 * std::fmod(k * 0.41421356, 1.0) * 2.5;
    const double r2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
    v += (k % 2 ? 0.25 : -0.25) * std::exp(-r2 / (2 * (3 + k % 5) * (3 + k % 5)));
  }
  return static_cast<float>(v);
}

TEST(Keypoints, MatchesRecoverTheWarpOfAnObliqueRotatedView) {
  const int W = 240, Hh = 240;
  Image ref(W, Hh), cur(W, Hh);
  for (int y = 0; y < Hh; ++y)
    for (int x = 0; x < W; ++x) ref(y, x) = texture(x, y);
  // cur(p) = ref(H^-1 p): a rotation of 100 degrees, a scale of 0.8, a perspective tilt; part of
  // the reference falls outside.
  const double a = 100 * M_PI / 180, s = 0.8;
  Eigen::Matrix3d Hk;
  Hk << s * std::cos(a), -s * std::sin(a), 0, s * std::sin(a), s * std::cos(a), 0, 6e-4, 3e-4, 1;
  Eigen::Matrix3d T1 = Eigen::Matrix3d::Identity(), T2 = Eigen::Matrix3d::Identity();
  T1(0, 2) = -120;
  T1(1, 2) = -120;
  T2(0, 2) = 135;
  T2(1, 2) = 110;
  const Eigen::Matrix3d Hrc = T2 * Hk * T1;  // reference pixel -> current pixel
  const Eigen::Matrix3d Hinv = Hrc.inverse();
  Mask cur_valid(W, Hh, 1);
  for (int y = 0; y < Hh; ++y)
    for (int x = 0; x < W; ++x) {
      const Eigen::Vector2d q = apply(Hinv, {x, y});
      cur(y, x) = texture(q.x(), q.y());
    }
  KeypointDetector det;
  KeypointSet kr, kc;
  ASSERT_TRUE(det.detect(ref.view(), nullptr, kr).ok());
  ASSERT_TRUE(det.detect(cur.view(), &cur_valid, kc).ok());
  EXPECT_GT(kr.points.size(), 100U);
  EXPECT_EQ(kr.points.size(), kr.descriptors.size());
  std::vector<KeypointMatch> m;
  match_keypoints(kr, kc, det.config(), m);
  ASSERT_GT(m.size(), 20U);
  const HomographyEstimate e = estimate_homography(kr, kc, m, det.config());
  ASSERT_TRUE(e.ok) << e.matches << " matches, " << e.inliers << " inliers";
  // The estimate maps the reference's points where the true warp does, within 2 pixels.
  double worst = 0;
  for (const Eigen::Vector2d& p :
       {Eigen::Vector2d(60, 60), Eigen::Vector2d(180, 60), Eigen::Vector2d(120, 180), Eigen::Vector2d(120, 120)})
    worst = std::max(worst, (apply(e.H, p) - apply(Hrc, p)).norm());
  EXPECT_LT(worst, 2.0) << e.inliers << " inliers of " << e.matches;
}

TEST(Keypoints, RansacIgnoresOutliers) {
  const Eigen::Matrix3d H = known_h();
  KeypointSet a, b;
  std::vector<KeypointMatch> m;
  for (int i = 0; i < 60; ++i) {
    const Eigen::Vector2d p(10 + (i * 37) % 200, 10 + (i * 53) % 200);
    Eigen::Vector2d q = apply(H, p);
    if (i % 3 == 0) q += Eigen::Vector2d(40 + i, -30 - i);  // a third are wrong matches
    a.points.push_back({static_cast<float>(p.x()), static_cast<float>(p.y())});
    b.points.push_back({static_cast<float>(q.x()), static_cast<float>(q.y())});
    m.push_back({i, i, 0});
  }
  KeypointConfig cfg;
  const HomographyEstimate e = estimate_homography(a, b, m, cfg);
  ASSERT_TRUE(e.ok);
  EXPECT_EQ(e.inliers, 40);
  EXPECT_LT((apply(e.H, {100, 100}) - apply(H, {100, 100})).norm(), 0.05);
}

TEST(Keypoints, HostileImagesGiveNoneAndNoMatch) {
  KeypointDetector det;
  KeypointSet k;
  Image flat(128, 128, 0.3F);
  ASSERT_TRUE(det.detect(flat.view(), nullptr, k).ok());
  EXPECT_TRUE(k.points.empty());
  Image tiny(16, 16, 0.3F);
  EXPECT_FALSE(det.detect(tiny.view(), nullptr, k).ok());
  std::vector<KeypointMatch> m;
  match_keypoints(k, k, det.config(), m);
  EXPECT_TRUE(m.empty());
  EXPECT_FALSE(estimate_homography(k, k, m, det.config()).ok);
}

}  // namespace
}  // namespace msvs
