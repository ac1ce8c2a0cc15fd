#!/usr/bin/env python3
"""The simulator's true ETG camera poses, written in the frame of a model (docs/benchmarks.md,
issue 7), to see what map-gaze's errors are with a perfect localization on that model's mesh.

  /usr/bin/python3 bench/true_poses_in_model_frame.py --data DATA --results OUT --participant P01 \
      --out OUT_TRUE/localization/P01/camera_trajectory.txt

OUT/slam/trajectory.txt (the model's trajectory) is aligned to DATA/groundtruth/scan_trajectory.txt
rigidly (Umeyama without scale, as a3d-eval and gaze_error_outliers.py do);
DATA/groundtruth/recordings/P/camera_trajectory.txt is mapped through the inverse of that
alignment and written as a TUM trajectory (world_from_camera, metres) that map-gaze reads as
its `trajectory` parameter. Needs numpy only.
"""
import argparse
import os

import numpy as np

from gaze_error_outliers import load_tum
from trajectory_error_by_aisle import rigid_alignment  # same folder


def quaternion_to_matrix(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_to_quaternion(r):
    w = np.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2, r[2, 1] - r[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2, r[0, 2] - r[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2, r[1, 0] - r[0, 1])
    return x, y, z, w


def truth_from_model(data, results):
    """R, t taking the model's frame to the truth's: results/slam/trajectory.txt aligned to
    data/groundtruth/scan_trajectory.txt (Umeyama, no scale)."""
    model = load_tum(f"{results}/slam/trajectory.txt")
    truth = load_tum(f"{data}/groundtruth/scan_trajectory.txt")
    common = [t for t in model if t in truth]
    if len(common) < 3:
        raise SystemExit(f"{results}/slam/trajectory.txt: only {len(common)} timestamps in common with the truth")
    return rigid_alignment(np.array([model[t][:3] for t in common]), np.array([truth[t][:3] for t in common]))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--results", required=True)
    parser.add_argument("--participant", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    truth_from_model_r, truth_from_model_t = truth_from_model(args.data, args.results)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    source = f"{args.data}/groundtruth/recordings/{args.participant}/camera_trajectory.txt"
    with open(source) as f, open(args.out, "w") as out:
        out.write("# trajectory, world_from_camera (metres): the true poses in the model's frame\n")
        out.write("# timestamp tx ty tz qx qy qz qw\n")
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            values = line.split()
            position = np.array([float(v) for v in values[1:4]])
            rotation = quaternion_to_matrix(*[float(v) for v in values[4:8]])
            model_position = truth_from_model_r.T @ (position - truth_from_model_t)
            model_rotation = truth_from_model_r.T @ rotation
            out.write("%s %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n"
                      % (values[0], *model_position, *matrix_to_quaternion(model_rotation)))


if __name__ == "__main__":
    main()
