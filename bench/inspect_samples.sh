#!/usr/bin/env bash
# Prints the key numbers `a3d inspect --json` reports for every real sample in
# ../shared/data, and the error for a few corrupted copies (made in a temp dir).
# Usage: bench/inspect_samples.sh [path/to/a3d]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
A3D="${1:-$ROOT/build/client/a3d}"
DATA="${A3D_SHARED_DATA:-$ROOT/../shared/data}"

summarize() {
  python3 "$ROOT/bench/summarize_inspect.py"
}

for path in etg/neon_demo etg/tobii_g2_glassesviewer etg/tobii_g2_mobilegazemapping/gazeData_world.tsv \
            rgbd/tum_fr1_xyz_lists rgbd/livingroom1_micro rgbd/icl_5frames_gt; do
  [[ -e "$DATA/$path" ]] || { echo "$path: absent"; continue; }
  echo "$path"
  "$A3D" inspect --json "$DATA/$path" 2>/dev/null | summarize
done

TMP="$(mktemp -d)"; trap 'rm -rf "$TMP"' EXIT
corrupt() {  # name, then commands run inside the copy
  local name="$1"; shift
  echo "corrupted: $name"
  "$A3D" inspect "$TMP/$name" 2>&1 >/dev/null | sed 's/^/  /' || true
}
if [[ -d "$DATA/etg/neon_demo" ]]; then
  cp -r "$DATA/etg/neon_demo" "$TMP/neon_truncated_imu"; chmod -R u+w "$TMP/neon_truncated_imu"
  truncate -s 7000 "$TMP/neon_truncated_imu/imu ps1.raw"; corrupt neon_truncated_imu
fi
if [[ -d "$DATA/etg/tobii_g2_glassesviewer" ]]; then
  cp -r "$DATA/etg/tobii_g2_glassesviewer" "$TMP/g2_garbled"; chmod -R u+w "$TMP/g2_garbled"
  live="$TMP/g2_garbled/segments/1/livedata.json.gz"
  zcat "$live" | sed '118s/.*/{"ts":484900000,"s":0,"gp":[0.5,/' | gzip > "$live.new" && mv "$live.new" "$live"
  corrupt g2_garbled
fi
if [[ -d "$DATA/etg/tobii_g2_mobilegazemapping" ]]; then
  cp -r "$DATA/etg/tobii_g2_mobilegazemapping" "$TMP/tsv_missing_column"; chmod -R u+w "$TMP/tsv_missing_column"
  cut -f1,2,3,4 "$DATA/etg/tobii_g2_mobilegazemapping/gazeData_world.tsv" > "$TMP/tsv_missing_column/gazeData_world.tsv"
  echo "corrupted: tsv_missing_column"
  "$A3D" inspect "$TMP/tsv_missing_column/gazeData_world.tsv" 2>&1 >/dev/null | sed 's/^/  /' || true
  cp -r "$DATA/etg/tobii_g2_mobilegazemapping" "$TMP/tsv_nan"; chmod -R u+w "$TMP/tsv_nan"
  awk -F'\t' -v OFS='\t' 'NR==5{$4="nan"}1' "$DATA/etg/tobii_g2_mobilegazemapping/gazeData_world.tsv" > "$TMP/tsv_nan/gazeData_world.tsv"
  echo "corrupted: tsv_nan"
  "$A3D" inspect "$TMP/tsv_nan/gazeData_world.tsv" 2>&1 >/dev/null | sed 's/^/  /' || true
  cp -r "$DATA/etg/tobii_g2_mobilegazemapping" "$TMP/tsv_backwards"; chmod -R u+w "$TMP/tsv_backwards"
  sed -i '10s/^[0-9.]*/1.0000/' "$TMP/tsv_backwards/gazeData_world.tsv"
  echo "corrupted: tsv_backwards"
  "$A3D" inspect "$TMP/tsv_backwards/gazeData_world.tsv" 2>&1 >/dev/null | sed 's/^/  /' || true
  truncate -s 100000 "$TMP/tsv_backwards/worldCamera.mp4"
  cp "$DATA/etg/tobii_g2_mobilegazemapping/gazeData_world.tsv" "$TMP/tsv_backwards/"
  echo "corrupted: truncated worldCamera.mp4"
  "$A3D" inspect "$TMP/tsv_backwards/gazeData_world.tsv" 2>&1 >/dev/null | sed 's/^/  /' || true
fi
