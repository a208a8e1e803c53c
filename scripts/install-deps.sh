#!/usr/bin/env bash
# Installs the Debian 12 packages smoe builds against, only those missing.
# Run by `make test`, `make demo` and (with the argument fuzz) `make fuzz`; safe to run again (does nothing when all are present).
set -euo pipefail
PKGS=(build-essential cmake pkg-config
      libembree-dev libopenmesh-dev libeigen3-dev libopenimageio-dev openimageio-tools
      libtbb-dev libtinygltf-dev nlohmann-json3-dev libcli11-dev libfmt-dev
      libgtest-dev libgmock-dev libbenchmark-dev libxxhash-dev libpng-dev libdeflate-dev libzstd-dev
      time     # GNU /usr/bin/time: bench/run.sh measures preprocessing's peak resident memory with `time -v`
      ffmpeg   # smoe render --video encodes H.264 MP4 with it (src/io/video.cpp)
      libcpp-httplib-dev libturbojpeg0-dev)  # smoe view: its HTTP server and JPEG frames
# `make fuzz` (scripts/install-deps.sh fuzz) also needs clang and its libFuzzer runtime.
[ "${1:-}" = fuzz ] && PKGS+=(clang libclang-rt-14-dev)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "install-deps: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  SUDO=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
