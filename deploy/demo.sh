#!/usr/bin/env bash
# The main job, as far as it exists today (see README "What the demo does"): builds a3d,
# then inspects every real sample recording and scan in ../shared/data, converts each
# recording into the neutral format under out/demo/, and inspects the converted copy.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${A3D_BUILD_DIR:-$ROOT/build}"
DATA="${A3D_SHARED_DATA:-$ROOT/../shared/data}"
OUT="$ROOT/out/demo"
bash "$ROOT/deploy/build.sh"
A3D="$BUILD_DIR/client/a3d"

if [[ ! -d "$DATA" ]]; then
  echo "demo: no sample data at $DATA (set A3D_SHARED_DATA); nothing to inspect." >&2
  echo "demo: try: $A3D inspect PATH   on any scan folder or ETG recording" >&2
  exit 0
fi
rm -rf "$OUT" && mkdir -p "$OUT"
for recording in "$DATA/etg/neon_demo" "$DATA/etg/tobii_g2_glassesviewer" \
                 "$DATA/etg/tobii_g2_mobilegazemapping/gazeData_world.tsv"; do
  [[ -e "$recording" ]] || continue
  name="$(basename "$(dirname "$recording")")_$(basename "$recording" | tr '.' '_')"
  echo "== $recording"
  "$A3D" inspect "$recording"
  "$A3D" import "$recording" --out "$OUT/$name"
  "$A3D" inspect "$OUT/$name" --json > "$OUT/$name.summary.json"
  echo "   neutral copy: $OUT/$name (summary: $OUT/$name.summary.json)"
done
for scan in "$DATA/rgbd/tum_fr1_xyz_lists" "$DATA/rgbd/livingroom1_micro" "$DATA/rgbd/icl_5frames_gt"; do
  [[ -e "$scan" ]] || continue
  echo "== $scan"
  "$A3D" inspect "$scan"
done
echo "demo: done; outputs in $OUT"
