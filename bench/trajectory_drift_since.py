#!/usr/bin/env python3
"""Drift of a built trajectory since one frame, without a global alignment.

The estimate is mapped onto the truth at frame REF (its pose there made equal to the true
one), then every STEP-th frame prints its position and rotation error: the error that
arose after REF, which an ATE alignment over the whole scan would smear out.

usage: trajectory_drift_since.py ESTIMATE.txt TRUTH.txt REF_INDEX [STEP]
(TUM trajectories; REF_INDEX and the printed indices count the truth's poses)
"""
import sys

import numpy as np


def rotation_from_quaternion(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def read_tum(path):
    poses = {}
    with open(path) as f:
        for line in f:
            if line.startswith('#') or not line.strip():
                continue
            v = [float(a) for a in line.split()]
            pose = np.eye(4)
            pose[:3, :3] = rotation_from_quaternion(*v[4:8])
            pose[:3, 3] = v[1:4]
            poses[round(v[0], 3)] = pose
    return poses


def main():
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    estimate, truth = read_tum(sys.argv[1]), read_tum(sys.argv[2])
    stamps = sorted(truth)
    reference_index, step = int(sys.argv[3]), int(sys.argv[4]) if len(sys.argv) > 4 else 25
    if not 0 <= reference_index < len(stamps) or stamps[reference_index] not in estimate:
        sys.exit(f'frame {reference_index} has no pose in {sys.argv[1]}')
    reference = stamps[reference_index]
    truth_from_estimate = truth[reference] @ np.linalg.inv(estimate[reference])
    for index, stamp in enumerate(stamps):
        if index % step or stamp not in estimate:
            continue
        mapped = truth_from_estimate @ estimate[stamp]
        error_m = np.linalg.norm(mapped[:3, 3] - truth[stamp][:3, 3])
        relative = mapped[:3, :3].T @ truth[stamp][:3, :3]
        angle_deg = np.degrees(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1, 1)))
        print(f'{index} {error_m * 100:.1f} cm {angle_deg:.2f} deg')


if __name__ == '__main__':
    main()
