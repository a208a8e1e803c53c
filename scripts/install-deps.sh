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
      libcpp-httplib-dev libturbojpeg0-dev  # smoe view: its HTTP server and JPEG frames
      python3)  # bench/view.sh's client and the viewer's browser test (tests/view/browser_test.py)
# Wanted but not needed: without chromium the viewer's browser test is not registered (CMake says so),
# so a machine where it cannot be installed still builds and tests the rest.
OPTIONAL=(chromium)
# `make fuzz` (scripts/install-deps.sh fuzz) also needs clang and its libFuzzer runtime.
[ "${1:-}" = fuzz ] && PKGS+=(clang libclang-rt-14-dev)
installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
missing=() optional=()
for p in "${PKGS[@]}"; do installed "$p" || missing+=("$p"); done
for p in "${OPTIONAL[@]}"; do installed "$p" || optional+=("$p"); done
[ ${#missing[@]} -eq 0 ] && [ ${#optional[@]} -eq 0 ] && exit 0
all=("${missing[@]}" "${optional[@]}")
echo "install-deps: installing ${all[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if ! command -v sudo >/dev/null; then
    if [ ${#missing[@]} -eq 0 ]; then
      echo "install-deps: no root or sudo to install ${optional[*]}: the viewer's browser test will not be registered" >&2
      exit 0
    fi
    echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1
  fi
  SUDO=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
[ ${#missing[@]} -eq 0 ] || $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
if [ ${#optional[@]} -ne 0 ] && ! $SUDO apt-get install -y -qq --no-install-recommends "${optional[@]}"; then
  echo "install-deps: could not install ${optional[*]}: the viewer's browser test will not be registered" >&2
fi
