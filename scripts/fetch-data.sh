#!/usr/bin/env bash
# Real third-party data from Debian packages, unpacked into .cache/data without installing them:
#  - Landsat 7 ETM+ L7_ETMs.tif from r-cran-stars (no R needed).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=.cache/data
L7="$DATA/stars/usr/lib/R/site-library/stars/tif/L7_ETMs.tif"
if [ ! -f "$L7" ]; then
  mkdir -p "$DATA/deb"
  ( cd "$DATA/deb" && apt-get download r-cran-stars >/dev/null 2>&1 || { apt-get update -qq && apt-get download r-cran-stars; } )
  dpkg -x "$DATA"/deb/r-cran-stars_*.deb "$DATA/stars"
fi
test -f "$L7" && echo "data: $L7"
