#!/usr/bin/env python3
"""Where a shop-scan trajectory's error lies, aisle by aisle (docs/benchmarks.md, issue 5).

    /usr/bin/python3 bench/trajectory_error_by_aisle.py ESTIMATE.txt TRUTH.txt

Both files are TUM trajectories (world_from_camera). The estimate is aligned to the truth
rigidly (Umeyama without scale, as a3d-eval does), then for each aisle of an a3d-sim scan
path (a run of frames at one true y, walked there and back along x) it prints:
  - how much the two passes disagree: for each frame on the way back, the distance between
    its position error and that of the nearest frame on the way there (within 10 cm);
  - the mean error vector in 3 m bins of x, which shows a slow bend of the aisle.
Needs numpy only (Debian's python3-numpy).
"""
import sys

import numpy as np


def read_tum(path):
    poses = {}
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            values = line.split()
            poses[round(float(values[0]), 4)] = np.array([float(v) for v in values[1:4]])
    return poses


def rigid_alignment(source, target):
    """R, t minimising |R source + t - target| (Umeyama, no scale)."""
    mean_s, mean_t = source.mean(0), target.mean(0)
    u, _, vt = np.linalg.svd((target - mean_t).T @ (source - mean_s))
    d = np.eye(3)
    d[2, 2] = np.sign(np.linalg.det(u @ vt))
    rotation = u @ d @ vt
    return rotation, mean_t - rotation @ mean_s


def aisles(true_positions, min_frames=300):
    """Runs of consecutive frames at one true y (rounded to 0.5 m), at least min_frames long."""
    labels = np.round(true_positions[:, 1] * 2) / 2
    runs, start = [], 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            if i - start >= min_frames:
                runs.append((start, i))
            start = i
    return runs


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    estimate, truth = read_tum(sys.argv[1]), read_tum(sys.argv[2])
    stamps = sorted(t for t in estimate if t in truth)
    if len(stamps) < 10:
        sys.exit("fewer than 10 timestamps in common between %s and %s" % (sys.argv[1], sys.argv[2]))
    true_positions = np.array([truth[t] for t in stamps])
    estimated = np.array([estimate[t] for t in stamps])
    rotation, translation = rigid_alignment(estimated, true_positions)
    error = estimated @ rotation.T + translation - true_positions
    print("poses %d, ATE RMSE %.2f mm" % (len(stamps), 1000 * np.sqrt((error ** 2).sum(1).mean())))
    for first, last in aisles(true_positions):
        positions, errors = true_positions[first:last], error[first:last]
        turn = int(np.argmax(positions[:, 0]))
        there, back = np.arange(turn), np.arange(turn, len(positions))
        disagreement = []
        for j in back:
            distance = np.linalg.norm(positions[there] - positions[j], axis=1)
            if len(distance) and distance.min() < 0.1:
                disagreement.append(np.linalg.norm(errors[there[np.argmin(distance)]] - errors[j]))
        disagreement = np.array(disagreement) if disagreement else np.zeros(1)
        print("aisle at y = %.1f m (%d poses): passes disagree by %.1f mm median, %.1f mm p90 (%d pairs)"
              % (positions[:, 1].mean(), len(positions), 1000 * np.median(disagreement),
                 1000 * np.percentile(disagreement, 90), len(disagreement)))
        for x0 in np.arange(np.floor(positions[:, 0].min()), positions[:, 0].max(), 3.0):
            in_bin = (positions[:, 0] >= x0) & (positions[:, 0] < x0 + 3)
            if in_bin.sum() >= 10:
                dx, dy, dz = 1000 * errors[in_bin].mean(0)
                print("  x %4.1f-%4.1f m: mean error (%5.1f, %5.1f, %5.1f) mm, %d poses" % (x0, x0 + 3, dx, dy, dz, in_bin.sum()))


if __name__ == "__main__":
    main()
