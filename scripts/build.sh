#!/usr/bin/env bash
# Installs the dependencies, configures and builds DSP-SLAM++.
#   BUILD_DIR   build folder                    (default: build)
#   BUILD_TYPE  Release | Debug | RelWithDebInfo (default: Release)
#   SANITIZE    '' | address | thread           (default: '')
#   CI=true     warnings become errors
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install_deps.sh

BUILD_DIR=${BUILD_DIR:-build}
BUILD_TYPE=${BUILD_TYPE:-Release}
SANITIZE=${SANITIZE:-}
WERROR=OFF
[ "${CI:-}" = "true" ] && WERROR=ON
JOBS=${JOBS:-$(nproc)}

GENERATOR=()
command -v ninja >/dev/null && GENERATOR=(-G Ninja)
if [ -f "$BUILD_DIR/CMakeCache.txt" ]; then GENERATOR=(); fi

cmake -S . -B "$BUILD_DIR" "${GENERATOR[@]}" \
  -DCMAKE_BUILD_TYPE="$BUILD_TYPE" -DDSPSLAM_SANITIZE="$SANITIZE" -DDSPSLAM_WERROR="$WERROR" \
  > "$BUILD_DIR.configure.log" 2>&1 || { cat "$BUILD_DIR.configure.log"; exit 1; }
echo "[build] $BUILD_TYPE build in $BUILD_DIR with $JOBS jobs"
cmake --build "$BUILD_DIR" -j "$JOBS"
