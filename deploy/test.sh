#!/usr/bin/env bash
# The whole default test suite: installs dependencies, builds, runs ctest (label "long"
# excluded; run it with `ctest --test-dir build -L long`). Tests that need ../shared/data
# skip with a message when it is absent.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${A3D_BUILD_DIR:-$ROOT/build}"
bash "$ROOT/deploy/build.sh"
ctest --test-dir "$BUILD_DIR" --output-on-failure --timeout 600 -j "$(nproc)" -LE long
