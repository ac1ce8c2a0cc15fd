#!/usr/bin/env bash
# The main job, as far as it exists today (see README "What the demo does"): builds, writes
# a synthetic shop-floor capture with a3d-sim, inspects its scan and recording, scores the
# ground truth against itself with a3d-eval, runs the service on it (deploy/service_demo.sh:
# a3d-server + a3d-worker, a3d-capture streams the scan and the recording, every job type
# runs, the results are printed), then inspects and imports every real sample recording and
# scan in ../shared/data.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${A3D_BUILD_DIR:-$ROOT/build}"
DATA="${A3D_SHARED_DATA:-$ROOT/../shared/data}"
OUT="$ROOT/out/demo"
bash "$ROOT/deploy/build.sh"
A3D="$BUILD_DIR/client/a3d"
rm -rf "$OUT" && mkdir -p "$OUT"

echo "== a3d-sim --preset small --seed 1 (about 1.5 minutes on 2 cores)"
SIM_ARGS=(--preset small --seed 1 --out "$OUT/sim")
if [[ -d "$DATA/products/grocery_iconic" ]]; then
  # Product photos for the packages when the shared data is there (else opencv-doc images).
  printf '{"shop": {"texture_dir": "%s"}}\n' "$DATA/products/grocery_iconic" > "$OUT/sim-config.json"
  SIM_ARGS+=(--config "$OUT/sim-config.json")
fi
"$BUILD_DIR/client/a3d-sim" "${SIM_ARGS[@]}"
"$A3D" inspect "$OUT/sim/scan"
"$A3D" inspect "$OUT/sim/recordings/P01"
echo "== a3d-eval self-check (ground truth scored against itself: all errors 0)"
"$BUILD_DIR/client/a3d-eval" --data "$OUT/sim" --write-groundtruth-results "$OUT/sim-groundtruth-results"
"$BUILD_DIR/client/a3d-eval" --data "$OUT/sim" --results "$OUT/sim-groundtruth-results" > "$OUT/sim-selfcheck.json"
echo "   report: $OUT/sim-selfcheck.json; previews: $OUT/sim/preview/"

echo "== the service: a3d-server and a3d-worker on loopback; a3d-capture streams the capture"
bash "$ROOT/deploy/service_demo.sh" "$OUT/sim" "$OUT/service"

if [[ ! -d "$DATA" ]]; then
  echo "demo: no real sample data at $DATA (set A3D_SHARED_DATA); done."
  exit 0
fi
for recording in "$DATA/etg/neon_demo" "$DATA/etg/tobii_g2_glassesviewer" \
                 "$DATA/etg/tobii_g2_mobilegazemapping/gazeData_world.tsv"; do
  [[ -e "$recording" ]] || continue
  name="$(basename "$(dirname "$recording")")_$(basename "$recording" | tr '.' '_')"
  echo "== $recording"
  "$A3D" inspect "$recording"
  "$A3D" import "$recording" --out "$OUT/$name"
  "$A3D" inspect "$OUT/$name" --json > "$OUT/$name.summary.json"
done
for scan in "$DATA/rgbd/tum_fr1_xyz_lists" "$DATA/rgbd/livingroom1_micro" "$DATA/rgbd/icl_5frames_gt"; do
  [[ -e "$scan" ]] || continue
  echo "== $scan"
  "$A3D" inspect "$scan"
done
echo "demo: done; outputs in $OUT"
