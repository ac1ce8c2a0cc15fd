"""Reads `a3d inspect --json` output on stdin and prints its key numbers on one line."""
import json
import sys

j = json.load(sys.stdin)
if j.get("kind") == "recording":
    g = j["gaze"]
    camera = "yes" if j["scene_camera"] else "none"
    print(f"  gaze {g['count']} (valid {g['valid']}, invalid {g['invalid']}), {g['rate_hz']:.2f} Hz, "
          f"{g['duration_s']:.3f} s, gaps {g['gaps']}; scene frames {j['scene_frames']['count']}; "
          f"size {j['scene_size']}; camera {camera}")
else:
    trajectory = j["trajectory"]["count"] if j["trajectory"] else 0
    print(f"  {j['layout']}: {j['frames']['associated']} frames; colour {j['colour']['count']} listed, "
          f"{j['colour']['files']['present']} present, {j['colour']['rate_hz']:.2f} Hz; "
          f"depth {j['depth']['count']}; trajectory {trajectory} poses")
