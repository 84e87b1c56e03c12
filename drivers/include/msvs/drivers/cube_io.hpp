// Cube files: multi-sample TIFF (libtiff) and ENVI (.hdr + raw). These are data sources, so they
// live in drivers/. Errors name the file and the problem; the CLI maps them to exit code 2.
#pragma once

#include <string>

#include "msvs/hal/cube.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

enum class TiffCompression { kNone, kDeflate, kLzw };
enum class TiffPlanar { kContiguous, kSeparate };
enum class EnviInterleave { kBsq, kBil, kBip };

struct CubeWriteOptions {
  SampleType sample_type = SampleType::kF32;  // the cube's own sample_type by default (see write_cube)
  bool use_cube_sample_type = true;
  TiffCompression compression = TiffCompression::kDeflate;
  TiffPlanar planar = TiffPlanar::kContiguous;
  EnviInterleave interleave = EnviInterleave::kBsq;
  bool big_endian = false;  // ENVI byte order 1
};

Result<Cube> read_tiff(const std::string& path);
Status write_tiff(const std::string& path, const Cube& cube, const CubeWriteOptions& options = {});

// `path` may name the header (.hdr) or the data file (.img/.raw/.dat/.bsq/...): the other is found.
Result<Cube> read_envi(const std::string& path);
// Writes `stem.hdr` and the data file `path` (or `path` + ".img" when `path` ends in .hdr).
Status write_envi(const std::string& path, const Cube& cube, const CubeWriteOptions& options = {});

// Dispatch on the extension: .tif/.tiff -> TIFF, .hdr/.img/.raw/.dat/.bsq/.bil/.bip -> ENVI.
Result<Cube> read_cube(const std::string& path);
Status write_cube(const std::string& path, const Cube& cube, const CubeWriteOptions& options = {});

// Quantise a [0,1] sample to an integer storage type exactly as the readers de-quantise it, so that
// value -> store -> load is the identity for values that came from that type.
float quantise(float v, SampleType t);

}  // namespace msvs
