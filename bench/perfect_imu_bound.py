#!/usr/bin/env python3
"""What a perfect IMU could do between searches (docs/benchmarks.md, issue 7, "The IMU between
searches"): the tracked frames between two consecutive relocalized (searched) frames of a
localize-recording result, up to --max-s apart, get the truth's relative motion from the
first search, with what it misses at the second taken out in proportion to time. Writes
OUT/localization/P/camera_trajectory.txt for map-gaze and a3d-eval.

  bench/perfect_imu_bound.py --data DATA --results RES --participant P01 --out OUT [--rotation-only]

--rotation-only keeps vision's positions. The truth's motion enters the model's frame through
the first search's pose. Needs numpy only.
"""
import argparse
import csv
import os

import numpy as np

from gaze_error_outliers import load_tum
from true_poses_in_model_frame import matrix_to_quaternion, quaternion_to_matrix  # same folder


def log_rotation(m):
    angle = np.arccos(np.clip((np.trace(m) - 1) / 2, -1, 1))
    if angle < 1e-9:
        return np.zeros(3)
    axis = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]) / (2 * np.sin(angle))
    return axis * angle


def exp_rotation(w):
    angle = np.linalg.norm(w)
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--results", required=True)
    parser.add_argument("--participant", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--max-s", type=float, default=3.0)
    parser.add_argument("--rotation-only", action="store_true")
    args = parser.parse_args()
    truth = load_tum(f"{args.data}/groundtruth/recordings/{args.participant}/camera_trajectory.txt")
    trajectory_path = f"{args.results}/localization/{args.participant}/camera_trajectory.txt"
    estimated = load_tum(trajectory_path)
    rows = list(csv.DictReader(open(f"{args.results}/localization/{args.participant}/frames.csv")))
    keys = [int(round(int(r["timestamp_ns"]) / 1e6)) for r in rows]
    rotation = {k: quaternion_to_matrix(*v[3:7]) for k, v in estimated.items()}
    position = {k: v[:3].copy() for k, v in estimated.items()}
    true_rotation = {k: quaternion_to_matrix(*v[3:7]) for k, v in truth.items()}
    searched = [i for i, r in enumerate(rows) if r["status"] == "relocalized" and r["inertial"] == "0"]
    replaced = 0
    for a, b in zip(searched, searched[1:]):
        ka, kb = keys[a], keys[b]
        between = range(a + 1, b)
        if b - a < 2 or (kb - ka) / 1000 > args.max_s:
            continue
        if any(rows[i]["status"] != "tracked" or rows[i]["inertial"] == "1" or keys[i] not in rotation for i in between):
            continue
        relative = lambda k: true_rotation[ka].T @ true_rotation[k]  # camera frame: the same in any world frame
        miss = log_rotation((rotation[ka] @ relative(kb)).T @ rotation[kb])
        if np.degrees(np.linalg.norm(miss)) > 1.0:  # as the stage: one of the two searches is wrong
            continue
        # the truth's displacement, turned into the model's frame through the first search's pose
        displacement = lambda k: rotation[ka] @ true_rotation[ka].T @ (truth[k][:3] - truth[ka][:3])
        for i in between:
            k = keys[i]
            s = (k - ka) / (kb - ka)
            rotation[k] = rotation[ka] @ relative(k) @ exp_rotation(s * miss)
            if not args.rotation_only:
                position[k] = position[ka] + displacement(k) + s * (position[kb] - position[ka] - displacement(kb))
            replaced += 1
    os.makedirs(f"{args.out}/localization/{args.participant}", exist_ok=True)
    with open(f"{args.out}/localization/{args.participant}/camera_trajectory.txt", "w") as out:
        out.write("# trajectory, world_from_camera (metres)\n# timestamp tx ty tz qx qy qz qw\n")
        for line in open(trajectory_path):
            if line.startswith("#") or not line.strip():
                continue
            stamp = line.split()[0]
            k = int(round(float(stamp) * 1000))
            out.write("%s %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n" % (stamp, *position[k], *matrix_to_quaternion(rotation[k])))
    print(f"{args.participant}: {replaced} frames between searches given the truth's relative motion")


if __name__ == "__main__":
    main()
