// Image registration for large displacements: the reference view is found in the current image
// globally, then followed frame to frame. Pure: images in, homography and pose out; no I/O, no
// clock, no allocation once sized (set_reference sizes every buffer).
//
// - HomographyAligner: direct alignment of the current image onto the reference through a
//   homography H (reference pixel -> current pixel), by ESM on SL(3) (Benhimane and Malis,
//   "Real-time image-based tracking of planes using efficient second-order minimization", IROS
//   2004) with an affine illumination model I*(p) = a I(H p) + b (Silveira and Malis, "Real-time
//   visual tracking under arbitrary illumination changes", CVPR 2007), coarse-to-fine on image
//   pyramids. Scored by the zero-mean normalised cross-correlation (ZNCC) over the overlap.
// - GlobalRegistrar: rotation and scale hypotheses from Fourier-Mellin (phase correlation of the
//   log-polar magnitude spectra, with the high-pass emphasis of Reddy and Chatterji, "An FFT-based
//   technique for translation, rotation, and scale-invariant image registration", IEEE TIP 1996;
//   the magnitude spectrum is symmetric, so each rotation theta is also tried as theta + 180 deg),
//   the translation of each by phase correlation, each hypothesis refined by the aligner and kept
//   only when its ZNCC passes a threshold; where none passes, an exhaustive similarity search, and
//   then the homography of matched keypoints (keypoints.hpp: strongly oblique or partly
//   overlapping views, where no similarity is near enough for direct alignment to converge).
// - pose_from_homography / homography_from_pose: with the plane n^T X = d known in the desired
//   camera frame, H = K (R + t n^T / d) K^-1 for (R, t) = cMcd, so the pose follows without the
//   ambiguity of a general decomposition.
#pragma once

#include <Eigen/Core>
#include <array>
#include <complex>
#include <memory>
#include <vector>

#include "msvs/control/dvs.hpp"  // PlaneDepth
#include "msvs/control/keypoints.hpp"
#include "msvs/hal/camera_model.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/pose.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

// Mean of 2x2 blocks, level by level, with a validity mask (a coarse pixel is valid when all four
// fine ones are). Level 0 is a copy of the input.
class ImagePyramid {
 public:
  // Levels down to `min_side` pixels on the shorter side (at least one level).
  void build(ConstImageView im, const Mask* valid, int min_side, int max_levels);
  [[nodiscard]] int levels() const { return static_cast<int>(img_.size()); }
  [[nodiscard]] const Image& image(int l) const { return img_[static_cast<std::size_t>(l)]; }
  [[nodiscard]] const Mask& mask(int l) const { return mask_[static_cast<std::size_t>(l)]; }

 private:
  std::vector<Image> img_;
  std::vector<Mask> mask_;
};

struct AlignConfig {
  int max_iterations = 30;  // per level
  double step_tolerance_px =
      0.02;                  // stop a level when the update moves no point more than about this (pixels of the level)
  int finest_level = 0;      // align down to this pyramid level (0: full resolution)
  int min_side = 24;         // coarsest level's shorter side
  int border = 2;            // pixels ignored at each side of a level
  double min_overlap = 0.2;  // of the reference's valid pixels, else the alignment fails
  bool illumination = true;  // estimate gain and bias
};

struct AlignResult {
  Eigen::Matrix3d H = Eigen::Matrix3d::Identity();  // reference pixel -> current pixel (level 0)
  double gain = 1, bias = 0;                        // I* = gain * I(H p) + bias
  double zncc = -1;                                 // at the finest level aligned
  double rmse = 0;                                  // of the illumination-corrected residual
  double overlap = 0;                               // fraction of valid reference pixels used
  int iterations = 0;                               // over all levels
  bool ok = false;                                  // enough overlap at every level
  const char* failure = "";                         // why not ok: overlap, gain, degenerate, plane
};

class HomographyAligner {
 public:
  Status configure(const AlignConfig& cfg);
  [[nodiscard]] const AlignConfig& config() const { return cfg_; }
  // The reference image (and its validity); builds its pyramid and gradients.
  Status set_reference(ConstImageView ref, const Mask* valid);
  // Builds the current image's pyramid (once per frame; align() may then run several times).
  Status set_current(ConstImageView cur, const Mask* valid);
  // Aligns from `H0` (level-0 pixels), starting at pyramid level `start_level` (clamped to the
  // pyramid) and ending at `end_level` (-1: the configured finest level). H0 may alias out.H.
  Status align(const Eigen::Matrix3d& H0, int start_level, AlignResult& out, int end_level = -1);
  [[nodiscard]] int levels() const { return ref_.levels(); }
  [[nodiscard]] const ImagePyramid& reference() const { return ref_; }
  [[nodiscard]] const ImagePyramid& current() const { return cur_; }

 private:
  // One level: ESM iterations; returns false when the overlap is too small.
  bool align_level(int l, Eigen::Matrix3d& G, double& a, double& b, AlignResult& out);
  AlignConfig cfg_;
  ImagePyramid ref_, cur_;
  std::vector<Image> ref_gu_, ref_gv_;
  Image warped_;
  Mask warped_valid_;
  double a0_ = 1;  // the gain the alignment started from
  static constexpr int kBlockRows = 256;
  Eigen::Matrix<float, Eigen::Dynamic, 11, Eigen::RowMajor> block_;  // [J | e] of a block of pixels
};

struct RegistrationConfig {
  int size = 128;                  // Fourier-Mellin working image (square, power of two)
  int peaks = 3;                   // rotation-scale peaks taken from the log-polar correlation
  int verify_level_side = 48;      // hypotheses are first refined down to the level of about this side
  int keep = 2;                    // ... and the best `keep` down to the aligner's finest level
  double min_zncc = 0.5;           // a hypothesis below this is refused
  double good_enough_zncc = 0.97;  // one this good at the verification level ends the coarse round
  double min_scale = 0.4;          // scale hypotheses outside [min_scale, 1 / min_scale] are dropped
  // With set_plane: see plane_inconsistency. Correct alignments of noisy 96 px views reach 0.03-0.1, the
  // wrong ones seen (another scene, a diverged start) 0.3 and more.
  double max_plane_inconsistency = 0.15;
  // The fallback search where no Fourier-Mellin hypothesis verifies: similarity transforms on
  // search_size images, every search_step_deg and search_scales scales over [min_scale, 1/min_scale];
  // the best search_keep (by ZNCC) refined.
  int search_size = 32;
  double search_step_deg = 10;
  int search_scales = 7;
  int search_keep = 4;
  // The last stage, where neither a Fourier-Mellin hypothesis nor the search verifies: the
  // homography of matched keypoints, refined and verified as the others (off by default until the
  // evaluation covers it: msvs sim --keypoints, the look-at benchmark).
  bool keypoints = false;
  KeypointConfig keypoint;
};

struct RegistrationResult {
  AlignResult best;
  bool accepted = false;
  int hypotheses = 0;           // tried
  bool searched = false;        // the exhaustive search ran (no Fourier-Mellin hypothesis verified)
  bool keypoint_stage = false;  // the keypoint stage ran (neither verified)
  int keypoint_matches = 0, keypoint_inliers = 0;
  double rotation_deg = 0, scale = 1;  // of the winning Fourier-Mellin hypothesis (before refinement)
  // Every hypothesis tried: its start (rotation, scale) and the ZNCC it reached (for the log).
  struct Tried {
    double rotation_deg, scale, zncc;
    bool refined;  // taken down to the finest level
    const char* failure;
    double inconsistency;  // plane_inconsistency of its homography (with set_plane; else 0)
  };
  std::vector<Tried> tried;
};

class GlobalRegistrar {
 public:
  GlobalRegistrar();
  ~GlobalRegistrar();
  GlobalRegistrar(const GlobalRegistrar&) = delete;
  GlobalRegistrar& operator=(const GlobalRegistrar&) = delete;
  Status configure(const RegistrationConfig& cfg, const AlignConfig& align);
  Status set_reference(ConstImageView ref, const Mask* valid);
  // The camera and the plane, when known: a hypothesis whose homography no pose over this plane
  // produces (plane_inconsistency above the configured limit) is refused.
  void set_plane(const Intrinsics& cam, const PlaneDepth& plane);
  // Registers `cur` against the reference from scratch.
  Status register_image(ConstImageView cur, const Mask* valid, RegistrationResult& out);
  // The aligner holding both pyramids (the tracker reuses it frame to frame).
  HomographyAligner& aligner() { return aligner_; }

 private:
  struct Impl;
  [[nodiscard]] bool plausible(const Eigen::Matrix3d& H) const;
  Status refine(std::size_t first, int verify_level);
  RegistrationConfig cfg_;
  HomographyAligner aligner_;
  std::unique_ptr<Impl> impl_;
  Intrinsics cam_;
  PlaneDepth plane_;
  bool has_plane_ = false;
};

// The homography (reference pixel -> current pixel) of the relative pose cMcd over the plane
// n^T X = d of the desired camera frame, and back. pose_from_homography fails when H is singular.
Eigen::Matrix3d homography_from_pose(const Pose& cMcd, const Intrinsics& cam, const PlaneDepth& plane);
// How far H is from any homography a pose over the plane produces: G = K^-1 H K must act on the
// plane's directions as a scaled rotation, so its images of two orthonormal in-plane directions are
// orthogonal and of equal length. Returns max(|ratio of lengths - 1|, |cos of their angle|).
double plane_inconsistency(const Eigen::Matrix3d& H, const Intrinsics& cam, const PlaneDepth& plane);
Result<Pose> pose_from_homography(const Eigen::Matrix3d& H, const Intrinsics& cam, const PlaneDepth& plane);

}  // namespace msvs
