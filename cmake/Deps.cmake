# Third-party dependencies, all from Debian packages (see scripts/setup.sh).
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)

# Eigen is header-only; the cross build uses the host's headers.
find_path(EIGEN3_INCLUDE_DIR Eigen/Core PATHS /usr/include/eigen3 NO_CMAKE_FIND_ROOT_PATH REQUIRED)
add_library(msvs_eigen INTERFACE)
target_include_directories(msvs_eigen SYSTEM INTERFACE ${EIGEN3_INCLUDE_DIR})

# libtiff and libpng: link with the *static* link line everywhere. A static executable then pulls
# the .a archives; a dynamic one resolves the same names to shared objects (a harmless overlink).
pkg_check_modules(TIFF REQUIRED libtiff-4)
pkg_check_modules(PNG REQUIRED libpng)
add_library(msvs_tiff INTERFACE)
target_include_directories(msvs_tiff SYSTEM INTERFACE ${TIFF_INCLUDE_DIRS})
target_link_libraries(msvs_tiff INTERFACE ${TIFF_STATIC_LDFLAGS})
add_library(msvs_png INTERFACE)
target_include_directories(msvs_png SYSTEM INTERFACE ${PNG_INCLUDE_DIRS})
target_link_libraries(msvs_png INTERFACE ${PNG_STATIC_LDFLAGS})

# zstd compresses MCAP chunks; zlib's crc32 is MCAP's checksum (zlib comes with libpng's line).
pkg_check_modules(ZSTD REQUIRED libzstd)
pkg_check_modules(ZLIB REQUIRED zlib)
add_library(msvs_zstd INTERFACE)
target_include_directories(msvs_zstd SYSTEM INTERFACE ${ZSTD_INCLUDE_DIRS} ${ZLIB_INCLUDE_DIRS})
target_link_libraries(msvs_zstd INTERFACE ${ZSTD_STATIC_LDFLAGS} ${ZLIB_STATIC_LDFLAGS})

# Header-only command-line and config parsers (firmware only).
find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp NO_CMAKE_FIND_ROOT_PATH REQUIRED)
add_library(msvs_cli11 INTERFACE)
target_include_directories(msvs_cli11 SYSTEM INTERFACE ${CLI11_INCLUDE_DIR})

# toml++ (header-only) for the camera calibration and firmware config files.
find_path(TOMLPP_INCLUDE_DIR toml++/toml.h NO_CMAKE_FIND_ROOT_PATH REQUIRED)
add_library(msvs_toml INTERFACE)
target_include_directories(msvs_toml SYSTEM INTERFACE ${TOMLPP_INCLUDE_DIR})

# Host-only libraries for desk tools: OpenCV (figures), LibTorch (trainer), ViSP and Google Benchmark.
if(MSVS_HOST_TOOLS AND NOT CMAKE_CROSSCOMPILING)
  find_package(OpenCV QUIET COMPONENTS core imgproc imgcodecs)
  find_package(benchmark QUIET)
  pkg_check_modules(VISP QUIET IMPORTED_TARGET visp)
endif()
