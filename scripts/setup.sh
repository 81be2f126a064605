#!/usr/bin/env bash
# Installs what gst-stiffflop needs on Debian 12 (as root), then configures and builds it in
# ./build. Idempotent: packages already present are not reinstalled, an existing build is reused.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential meson ninja-build pkg-config cmake
  libgstreamer1.0-dev libgstreamer-plugins-base1.0-dev gstreamer1.0-tools
  gstreamer1.0-plugins-base gstreamer1.0-plugins-good gstreamer1.0-plugins-bad
  gstreamer1.0-plugins-ugly gstreamer1.0-libav
  libopencv-dev libeigen3-dev libjson-glib-dev libopenigtlink-dev
  libgtest-dev googletest
  gobject-introspection libgirepository1.0-dev gir1.2-gstreamer-1.0 gir1.2-gst-plugins-base-1.0
  python3-gi python3-gst-1.0 python3-numpy python3-opencv
  clang-format
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "== installing ${#missing[@]} Debian packages: ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

BUILD=${SF_BUILD_DIR:-build}
if [ ! -f "$BUILD/build.ninja" ]; then
  echo "== configuring $BUILD"
  meson setup "$BUILD" -Dwerror=true -Dbuildtype=debugoptimized
fi
echo "== building"
ninja -C "$BUILD"
