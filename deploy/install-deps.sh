#!/usr/bin/env bash
# Installs every Debian 12 package that Attention3D's build, tests and demo need.
# Non-interactive, idempotent, and fast (a dpkg query, no apt-get) when all is present.
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build ccache pkg-config git
  # core algorithms
  libeigen3-dev libopencv-dev libceres-dev libembree-dev
  libpcl-dev mpi-default-dev   # PCL's VTK config needs MPI::MPI_C (see docs/architecture.md)
  # service
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libabsl-dev
  libsqlite3-dev sqlite3 libcpp-httplib-dev libssl-dev
  libopenni2-dev               # a3d-capture: live ASUS Xtion / Kinect and .oni playback
  # utilities
  libspdlog-dev libfmt-dev nlohmann-json3-dev libcli11-dev libzstd-dev zlib1g-dev
  libtinygltf-dev              # fuse-mesh: the glTF binary (.glb) the server and viewers serve
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  python3-open3d               # bench/fusion_peer.py: Open3D's ScalableTSDFVolume, the peer
  # video: OpenCV's videoio uses FFmpeg; the ffmpeg tool makes test clips; opencv-doc images
  ffmpeg opencv-doc
)

missing=()
for pkg in "${PACKAGES[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)
  [[ "$status" == "install ok installed" ]] || missing+=("$pkg")
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
# A fresh machine has no package lists; an install that fails on stale lists retries after
# an update, so the common already-updated case costs no network round trip.
if [[ -z "$(ls -A /var/lib/apt/lists 2>/dev/null | grep -v -e lock -e partial)" ]] ||
   ! $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"; then
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
echo "install-deps: done"
