#!/usr/bin/env bash
# Robustness sweep (ctest label "long"): every file of every real sample, truncated to 0, 3,
# 50 and 97 % of its size, must make `a3d inspect` exit 0 or 1 (a clear error), never crash.
# Usage: tests/truncation_sweep.sh A3D_BINARY SHARED_DATA_DIR
set -uo pipefail
A3D="$1"; DATA="$2"
if [[ ! -d "$DATA" ]]; then echo "shared data not present at $DATA; skipping"; exit 0; fi
WORK="$(mktemp -d)"; trap 'rm -rf "$WORK"' EXIT
failures=0; runs=0
for sample in etg/neon_demo etg/tobii_g2_glassesviewer etg/tobii_g2_mobilegazemapping rgbd/livingroom1_micro \
              rgbd/tum_fr1_xyz_lists rgbd/icl_5frames_gt; do
  src="$DATA/$sample"; [[ -d "$src" ]] || continue
  while IFS= read -r file; do
    rel="${file#"$src"/}"
    for percent in 0 3 50 97; do
      rm -rf "$WORK/c"; cp -r "$src" "$WORK/c"; chmod -R u+w "$WORK/c"
      size=$(stat -c %s "$WORK/c/$rel"); truncate -s $((size * percent / 100)) "$WORK/c/$rel"
      target="$WORK/c"; [[ "$sample" == *mobilegazemapping ]] && target="$WORK/c/gazeData_world.tsv"
      timeout 120 "$A3D" inspect "$target" > /dev/null 2> "$WORK/err"; rc=$?
      runs=$((runs + 1))
      if [[ $rc -ne 0 && $rc -ne 1 ]]; then
        failures=$((failures + 1)); echo "FAIL exit $rc: $sample/$rel truncated to $percent %"; head -3 "$WORK/err"
      fi
    done
  done < <(find "$src" -type f -size -3M | sort | head -60)
done
echo "$((runs - failures)) passed, $failures failed"
[[ $failures -eq 0 ]]
