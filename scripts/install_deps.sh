#!/usr/bin/env bash
# Installs the Debian packages racer builds against, only when some are missing.
set -euo pipefail
packages=(build-essential cmake pkg-config libeigen3-dev libceres-dev libpcl-dev libopencv-dev
  libyaml-cpp-dev libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev
  libspdlog-dev
  # ROS1 bags without ROS (racer::datasets) and the test-bag generator (tests/data/bags)
  librosbag-storage-dev libsensor-msgs-dev libgeometry-msgs-dev libnav-msgs-dev
  python3-rosbag python3-sensor-msgs python3-geometry-msgs python3-nav-msgs
  # OpenNI2 depth cameras (racer live --device openni2)
  libopenni2-dev
  # MAVLink interop test with node-mavlink (tests/link/node, scripts/install_node_deps.sh),
  # Python bindings (python/) and their tests, headless browser for the run viewer test
  pybind11-dev python3-dev python3-numpy python3-pytest chromium nodejs
  # libFuzzer harnesses (fuzz/, scripts/fuzz.sh) and the sanitizer runtimes
  clang libclang-rt-14-dev)
# npm bundles three.js into the run viewer at build time (viewer/) and installs node-mavlink;
# Node.js builds that ship their own npm (e.g. NodeSource) conflict with Debian's npm package,
# so only add it when absent.
command -v npm >/dev/null 2>&1 || packages+=(npm)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#packages[@]} packages present" >&2
  exit 0
fi
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
echo "install_deps: installing ${missing[*]}" >&2
$SUDO apt-get update
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
