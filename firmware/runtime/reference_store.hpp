// The reference view kept across restarts (`reference.path`): after a watchdog restart the robot is
// usually no longer at the goal, so the reference captured there must survive the process. The file
// holds the fused reference image and its validity, the capture the fusion was fitted on (PCA and
// Pixel Selection fit on it), the fusion method, the size, the capture pose when known, the capture
// time and a CRC-32 over everything. It is replaced atomically: a temporary file in the same folder,
// fsync, rename over the old one, fsync of the folder (rename(2) is atomic within a file system;
// the folder's fsync makes the rename itself durable), so a crash or SIGKILL at any instant leaves
// the old reference or the new one, never a torn file.
#pragma once

#include <cstdint>
#include <string>

#include "msvs/hal/cube.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

struct StoredReference {
  std::string method;  // the fusion method that made `fused` (lb, ps, mean, snr, pca)
  Image fused;         // the mean of the fused captures, before the control blur
  Mask valid;
  Cube fit_cube;  // the capture the fusion was fitted on
  bool pose_known = false;
  double x_m = 0, y_m = 0, yaw_rad = 0;  // capture pose (odometry or the simulated truth)
  std::int64_t captured_unix_ns = 0;
};

// Writes `r` to `path` atomically (see above). Errors name the path and the failing call.
Status save_reference(const std::string& path, const StoredReference& r);
// Reads and checks a reference file: magic, version, sizes, CRC. Errors name the file and the problem.
Result<StoredReference> load_reference(const std::string& path);

}  // namespace msvs
