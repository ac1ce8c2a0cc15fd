#!/usr/bin/env python3
"""Pose errors of localize-recording's frames by how they were localized (docs/benchmarks.md,
issue 7): vision (tracked or relocalized on the model), bridged (triangulated corners) and
inertial (filled from the IMU), against the simulator's true ETG camera poses.

  /usr/bin/python3 bench/pose_error_by_kind.py --data DATA --results OUT --participant P01

Reads OUT/slam/trajectory.txt (the model's trajectory, aligned rigidly to
DATA/groundtruth/scan_trajectory.txt as a3d-eval does), OUT/localization/P/camera_trajectory.txt
and OUT/localization/P/frames.csv (its `bridged` and `inertial` columns), and
DATA/groundtruth/recordings/P/camera_trajectory.txt. Prints one JSON object per kind. Needs
numpy only.
"""
import argparse
import csv
import json

import numpy as np

from gaze_error_outliers import load_tum
from true_poses_in_model_frame import quaternion_to_matrix, truth_from_model  # same folder


def rotation_error_deg(a, b):
    cos = (np.trace(a.T @ b) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(cos, -1, 1))))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--results", required=True)
    parser.add_argument("--participant", required=True)
    args = parser.parse_args()
    truth_from_model_r, truth_from_model_t = truth_from_model(args.data, args.results)
    truth = load_tum(f"{args.data}/groundtruth/recordings/{args.participant}/camera_trajectory.txt")
    estimated = load_tum(f"{args.results}/localization/{args.participant}/camera_trajectory.txt")
    kinds = {}
    with open(f"{args.results}/localization/{args.participant}/frames.csv") as f:
        for row in csv.DictReader(f):
            key = int(round(int(row["timestamp_ns"]) / 1e6))
            if row["status"] == "lost":
                kind = "lost"
            elif row.get("inertial") == "1":
                kind = "inertial"
            elif row.get("bridged") == "1":
                kind = "bridged"
            else:
                kind = "vision"
            kinds[key] = kind
    errors = {}
    for key, kind in kinds.items():
        if kind == "lost" or key not in estimated or key not in truth:
            errors.setdefault(kind, ([], []))
            continue
        e, t = estimated[key], truth[key]
        position = truth_from_model_r @ e[:3] + truth_from_model_t
        rotation = truth_from_model_r @ quaternion_to_matrix(*e[3:7])
        position_errors, rotation_errors = errors.setdefault(kind, ([], []))
        position_errors.append(float(np.linalg.norm(position - t[:3])))
        rotation_errors.append(rotation_error_deg(rotation, quaternion_to_matrix(*t[3:7])))
    for kind in ("vision", "bridged", "inertial", "lost"):
        frames = sum(1 for k in kinds.values() if k == kind)
        entry = {"kind": kind, "frames": frames}
        if kind in errors and errors[kind][0]:
            p, r = np.array(errors[kind][0]) * 1000, np.array(errors[kind][1])
            entry.update({"position_error_mm_median": round(float(np.median(p)), 1),
                          "position_error_mm_mean": round(float(p.mean()), 1),
                          "position_error_mm_max": round(float(p.max()), 1),
                          "rotation_error_deg_median": round(float(np.median(r)), 3),
                          "rotation_error_deg_mean": round(float(r.mean()), 3),
                          "rotation_error_deg_max": round(float(r.max()), 3)})
        print(json.dumps(entry))


if __name__ == "__main__":
    main()
