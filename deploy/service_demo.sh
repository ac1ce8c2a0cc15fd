#!/usr/bin/env bash
# The service on one machine: starts a3d-server (loopback, free ports) and one a3d-worker,
# streams a capture folder written by a3d-sim through a3d-capture (the scan, then each
# recording), waits for every job, prints what came out, and runs the same stages locally
# with `a3d-worker run all`. Usage: deploy/service_demo.sh CAPTURE_DIR OUT_DIR
# (needs a build: deploy/build.sh; deploy/demo.sh calls this after generating the capture).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${A3D_BUILD_DIR:-$ROOT/build}"
CAPTURE="${1:?usage: service_demo.sh CAPTURE_DIR OUT_DIR}"
OUT="${2:?usage: service_demo.sh CAPTURE_DIR OUT_DIR}"
A3D="$BUILD_DIR/client/a3d"
rm -rf "$OUT" && mkdir -p "$OUT"

"$BUILD_DIR/server/a3d-server" --data-dir "$OUT/server" --grpc-port 0 --http-port 0 \
  > "$OUT/server.out" 2> "$OUT/server.log" &
SERVER_PID=$!
WORKER_PID=""
cleanup() {
  [[ -n "$WORKER_PID" ]] && kill "$WORKER_PID" 2>/dev/null || true
  kill "$SERVER_PID" 2>/dev/null || true
  wait 2>/dev/null || true
}
trap cleanup EXIT
# The server prints one line once both front ends listen; wait for it (or its death).
for _ in $(seq 1 600); do
  grep -q listening "$OUT/server.out" 2>/dev/null && break
  kill -0 "$SERVER_PID" 2>/dev/null || { echo "a3d-server failed:"; cat "$OUT/server.log"; exit 1; }
  sleep 0.1
done
LINE="$(grep listening "$OUT/server.out")"
GRPC="${LINE#*grpc=}"; GRPC="${GRPC%% *}"
HTTP="${LINE#*http=}"
echo "   $LINE"
export A3D_SERVER="$GRPC"
A3D_TOKEN="$(cat "$OUT/server/admin.token")"
export A3D_TOKEN

json_field() { python3 -c "import json,sys; d=json.load(sys.stdin); print($1)"; }
STUDY="$("$A3D" study create "demo shop" --description "a3d-sim capture" --json | json_field 'd["id"]["value"]')"
WORKER_TOKEN="$("$A3D" token create demo-worker --role worker --json | json_field 'd["token"]')"
CAPTURE_TOKEN="$("$A3D" token create demo-agent --role capture --study "$STUDY" --json | json_field 'd["token"]')"
echo "   study $STUDY; tokens for the worker and the capture agent created"

"$BUILD_DIR/workers/a3d-worker" --server "$GRPC" --token "$WORKER_TOKEN" --worker-id demo-worker \
  > "$OUT/worker.out" 2> "$OUT/worker.log" &
WORKER_PID=$!

CAPTURE_ARGS=(--server "$GRPC" --token "$CAPTURE_TOKEN" --study "$STUDY" --speed fast)
echo "== a3d-capture scan $CAPTURE/scan"
"$BUILD_DIR/client/capture/a3d-capture" "${CAPTURE_ARGS[@]}" scan "$CAPTURE/scan"
for recording in "$CAPTURE"/recordings/*/; do
  participant="$(basename "$recording")"
  echo "== a3d-capture recording $recording (participant $participant)"
  "$BUILD_DIR/client/capture/a3d-capture" "${CAPTURE_ARGS[@]}" recording "$recording" --participant "$participant"
done

echo "== every job (a3d job watch)"
for job in $("$A3D" job list --study "$STUDY" --json | json_field '" ".join(j["id"]["value"] for j in d.get("jobs", []))'); do
  "$A3D" job watch "$job"
done
echo "== the scan's model: a3d job submit build-model (RGB-D SLAM on the worker)"
SCAN_ID="$("$A3D" scan list --study "$STUDY" --json | json_field 'd["scans"][0]["id"]["value"]')"
MODEL_JOB="$("$A3D" job submit build-model --scan "$SCAN_ID" --json | json_field 'd["id"]["value"]')"
"$A3D" job watch "$MODEL_JOB"
"$A3D" model list --study "$STUDY"
"$A3D" job show "$MODEL_JOB"
echo "== the scan's mesh: a3d job submit fuse-mesh (TSDF fusion with the model's poses)"
MESH_JOB="$("$A3D" job submit fuse-mesh --scan "$SCAN_ID" --after "$MODEL_JOB" --json | json_field 'd["id"]["value"]')"
"$A3D" job watch "$MESH_JOB"
"$A3D" job show "$MESH_JOB"
echo "== 3D gaze: a3d job submit localize-recording, then map-gaze, per recording (inputs resolved when leased)"
MAP_JOBS=()
for recording in $("$A3D" recording list --study "$STUDY" --json | json_field '" ".join(r["id"]["value"] for r in d.get("recordings", []))'); do
  LOCALIZE_JOB="$("$A3D" job submit localize-recording --recording "$recording" --after "$MODEL_JOB" --json | json_field 'd["id"]["value"]')"
  MAP_JOBS+=("$("$A3D" job submit map-gaze --recording "$recording" --after "$LOCALIZE_JOB" --after "$MESH_JOB" --json | json_field 'd["id"]["value"]')")
done
for job in "${MAP_JOBS[@]}"; do
  "$A3D" job watch "$job"
  "$A3D" job show "$job"
done
echo "== what came out"
"$A3D" scan list --study "$STUDY"
"$A3D" recording list --study "$STUDY"
"$A3D" job list --study "$STUDY"
"$A3D" result list --study "$STUDY"
"$A3D" stats --study "$STUDY" || true
echo "== REST: curl http://$HTTP/v1/studies/$STUDY/recordings"
if command -v curl >/dev/null; then
  curl -s -H "Authorization: Bearer $A3D_TOKEN" "http://$HTTP/v1/studies/$STUDY/recordings" | head -c 600; echo
fi
echo "== the same stages locally: a3d-worker run all"
"$BUILD_DIR/workers/a3d-worker" run all --data "$CAPTURE" --out "$OUT/local"
echo "== a3d-eval on what run all made (SLAM trajectory, mesh, localization, gaze, fixations against the truth)"
"$BUILD_DIR/client/a3d-eval" --data "$CAPTURE" --results "$OUT/local" > "$OUT/local-eval.json"
python3 -c "import json,sys; s=json.load(open(sys.argv[1]))['slam']; print(f\"   slam.ate_rmse_m {s['ate_rmse_m']:.4f} over {s['associated_poses']} poses (report: {sys.argv[1]})\")" "$OUT/local-eval.json"
python3 -c "import json,sys; m=json.load(open(sys.argv[1])).get('mesh', {}); print('   mesh.accuracy_m', m.get('accuracy_m'), 'mesh.completeness', m.get('completeness'))" "$OUT/local-eval.json"
python3 -c "import json,sys; r=json.load(open(sys.argv[1])); l=r.get('localization', {}); g=r.get('gaze', {}); f=r.get('fixations', {}); print('   localization.rate', l.get('rate'), 'gaze.angular_error_deg_mean', g.get('angular_error_deg_mean'), 'gaze.euclidean_error_m_mean', g.get('euclidean_error_m_mean'), 'fixations.found_share', f.get('found_share'), 'fixations.onset_error_ms_mean', f.get('onset_error_ms_mean'))" "$OUT/local-eval.json"
echo "service demo: done; server data in $OUT/server, logs in $OUT/*.log"
