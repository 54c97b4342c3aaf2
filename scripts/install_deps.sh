#!/usr/bin/env bash
# Installs every Debian 12 package DSP-SLAM++ needs to build, test and benchmark.
# Idempotent: when everything is already installed it only checks, in well under a second.
set -euo pipefail

PACKAGES=(
  g++ cmake ninja-build ccache pkg-config git
  libeigen3-dev
  libopencv-dev
  libspdlog-dev nlohmann-json3-dev libcli11-dev libyaml-cpp-dev libzstd-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libembree-dev
  libceres-dev
  python3-onnx  # tests only: tools/make_test_yoloseg.py writes the segmenter's test model
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "[deps] all ${#PACKAGES[@]} Debian packages present"
  exit 0
fi

echo "[deps] installing ${#missing[@]} Debian packages: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "[deps] need root (or sudo) to run apt-get" >&2; exit 1; }
  SUDO="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "[deps] done"
