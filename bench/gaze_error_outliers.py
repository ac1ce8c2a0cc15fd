#!/usr/bin/env python3
"""Per-sample gaze errors of a map-gaze result against the simulator's truth, to see what the
Euclidean mean is made of (issue 7): the share of samples more than 10 cm off, their share of
the sum, the mean without them, and how many of them lie beyond the true point along the ray
(the ray went on through a place where the mesh has no surface) rather than in front of it.

  bench/gaze_error_outliers.py --data DATA --results OUT --participant P01

OUT/slam/trajectory.txt (the model's trajectory) is aligned to DATA/groundtruth/scan_trajectory.txt
(Horn, rigid, on common timestamps) as a3d-eval does; hits are OUT/gaze/P/gaze_hits.csv.
"""
import argparse
import csv

import numpy as np

from trajectory_error_by_aisle import rigid_alignment  # same folder


def load_tum(path):
    rows = np.loadtxt(path)
    return {int(round(r[0] * 1000)): r[1:] for r in rows}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True)
    parser.add_argument("--results", required=True)
    parser.add_argument("--participant", required=True)
    parser.add_argument("--outlier-m", type=float, default=0.1)
    args = parser.parse_args()
    model = load_tum(f"{args.results}/slam/trajectory.txt")
    truth = load_tum(f"{args.data}/groundtruth/scan_trajectory.txt")
    common = [t for t in model if t in truth]
    rotation, translation = rigid_alignment(np.array([model[t][:3] for t in common]),
                                            np.array([truth[t][:3] for t in common]))
    gaze_truth = {int(r["timestamp_ns"]): r for r in
                  csv.DictReader(open(f"{args.data}/groundtruth/recordings/{args.participant}/gaze_truth.csv"))}
    errors = []
    beyond = []  # the mapped point is farther from the eye than the true one
    for row in csv.DictReader(open(f"{args.results}/gaze/{args.participant}/gaze_hits.csv")):
        true = gaze_truth.get(int(row["timestamp_ns"]))
        if row["status"] not in ("hit", "unobserved") or not true or true["face_id"] in ("", "-1"):
            continue
        hit = rotation @ np.array([float(row[k]) for k in ("point_x_m", "point_y_m", "point_z_m")]) + translation
        true_point = np.array([float(true[k]) for k in ("point_x_m", "point_y_m", "point_z_m")])
        eye = np.array([float(true[k]) for k in ("eye_x_m", "eye_y_m", "eye_z_m")])
        errors.append(np.linalg.norm(hit - true_point))
        beyond.append(np.linalg.norm(hit - eye) > np.linalg.norm(true_point - eye))
    errors = np.array(errors)
    beyond = np.array(beyond)
    if errors.size == 0:
        raise SystemExit("no mapped sample has a true hit")
    outliers = errors > args.outlier_m
    print(f"{args.participant}: {errors.size} samples, Euclidean mean {1000 * errors.mean():.1f} mm, "
          f"median {1000 * np.median(errors):.1f} mm; {outliers.sum()} ({outliers.mean():.1%}) over "
          f"{100 * args.outlier_m:.0f} cm make {errors[outliers].sum() / errors.sum():.0%} of the sum; "
          f"mean without them {1000 * errors[~outliers].mean():.1f} mm; {(outliers & beyond).sum()} of them "
          f"beyond the true point, {(outliers & ~beyond).sum()} in front of it")


if __name__ == "__main__":
    main()
