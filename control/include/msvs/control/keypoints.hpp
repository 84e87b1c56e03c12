// Keypoints on a fused image and the homography between two views from their matches, for the
// global registration of strongly oblique, partly overlapping views (the look-at benchmark's
// starts), where a similarity hypothesis (Fourier-Mellin) is too far from the truth for direct
// alignment to converge. Pure: images in, keypoints and a homography out; no I/O, no clock.
//
// ORB's recipe (Rublee, Rabaud, Konolige and Bradski, "ORB: an efficient alternative to SIFT or
// SURF", ICCV 2011), written here because the firmware is static and carries no OpenCV:
//   - FAST-9 corners (Rosten and Drummond, ECCV 2006) on a scale pyramid (factor 1.3), ranked by
//     the Harris response, the best `per_level` kept per level;
//   - the orientation of the intensity centroid of a disc of radius 15;
//   - a 256-bit binary descriptor of pixel pairs drawn once from an isotropic Gaussian over a 31 x 31
//     patch (Calonder et al., BRIEF, ECCV 2010: their G II pattern; ORB learns its pairs, this is
//     the untrained variant), rotated by the orientation, on a smoothed image.
// Matching is mutual nearest neighbours in Hamming distance with Lowe's ratio test; the homography
// comes from RANSAC over 4-point DLT samples (Hartley and Zisserman, "Multiple View Geometry",
// 2nd ed., algorithms 4.2 and 4.6), refitted to its inliers; the random samples are seeded, so the
// result is the same on every run and platform.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <vector>

#include "msvs/hal/image.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

struct Keypoint {
  float x = 0, y = 0;  // level-0 pixels
  float angle = 0;     // radians
  float response = 0;  // Harris
  int level = 0;
  float scale = 1;  // level-0 pixels per level pixel
};

using Descriptor = std::array<std::uint64_t, 4>;

struct KeypointConfig {
  int fast_threshold = 12;  // on the image mapped to mean 128, standard deviation 40
  int per_level = 150;      // keypoints kept per pyramid level
  int levels = 6;
  double scale_factor = 1.3;
  int min_side = 48;             // a level smaller than this is not made
  int max_hamming = 70;          // of 256 bits
  double ratio = 0.85;           // best / second best distance
  int ransac_iterations = 2000;  // at most (adaptive: 99.9 % confidence)
  double inlier_px = 3.0;        // reprojection threshold at level 0
  int min_inliers = 12;
};

struct KeypointSet {
  std::vector<Keypoint> points;
  std::vector<Descriptor> descriptors;
};

struct KeypointMatch {
  int ref = 0, cur = 0;  // indices into the reference's and the current's sets
  int distance = 0;
};

struct HomographyEstimate {
  Eigen::Matrix3d H = Eigen::Matrix3d::Identity();  // reference pixel -> current pixel
  int matches = 0, inliers = 0;
  bool ok = false;
};

class KeypointDetector {
 public:
  void configure(const KeypointConfig& cfg) { cfg_ = cfg; }
  [[nodiscard]] const KeypointConfig& config() const { return cfg_; }
  // Keypoints and descriptors of `im` (pixels where `valid` is 0, when given, neither hold a
  // keypoint nor feed a descriptor's support).
  Status detect(ConstImageView im, const Mask* valid, KeypointSet& out);

 private:
  KeypointConfig cfg_;
  std::vector<Image> pyr_, smooth_;
  std::vector<Mask> mask_;
  Image tmp_;
};

// Mutual nearest neighbours under the ratio test and the distance bound.
void match_keypoints(const KeypointSet& ref, const KeypointSet& cur, const KeypointConfig& cfg,
                     std::vector<KeypointMatch>& out);
// RANSAC homography (reference -> current) from the matches.
HomographyEstimate estimate_homography(const KeypointSet& ref, const KeypointSet& cur,
                                       const std::vector<KeypointMatch>& matches, const KeypointConfig& cfg);
// The normalised DLT homography of n >= 4 correspondences (src -> dst); false when degenerate.
bool homography_dlt(const std::vector<Eigen::Vector2d>& src, const std::vector<Eigen::Vector2d>& dst,
                    Eigen::Matrix3d& H);

}  // namespace msvs
