#!/usr/bin/env python3
"""The front search's placements (detect-rois placements.json, found_by_front_search) against
an a3d-sim capture's true ROI placements: each must lie on a true front of its ROI's product.

Usage: front_search_check.py DATA OUT [--all]
  DATA  the capture (groundtruth/rois.json, groundtruth/scan_trajectory.txt,
        references/roi_definitions.json)
  OUT   the results: OUT/roi2d/placements.json, in the model's frame
The model's frame is its first camera's (build-model's convention), so the mesh's points are
taken to the capture's world by the first true scan pose. That is exact only up to the
SLAM's drift; a placement counts as right when the nearest true front's centre is its
product's. Prints the wrong ones (all with --all) and the counts. Needs numpy.
"""
import json
import sys

import numpy as np


def rotation(qx, qy, qz, qw):
    x, y, z, w = qx, qy, qz, qw
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    data, out, show_all = sys.argv[1], sys.argv[2], "--all" in sys.argv[3:]
    with open(f"{data}/groundtruth/scan_trajectory.txt") as f:
        first = next(line.split() for line in f if line.strip() and not line.startswith("#"))
    world_from_model_r = rotation(*map(float, first[4:8]))
    world_from_model_t = np.array(list(map(float, first[1:4])))
    with open(f"{data}/references/roi_definitions.json") as f:
        names = {r["id"]: r["name"] for r in json.load(f)["rois"]}
    with open(f"{data}/groundtruth/rois.json") as f:
        truth = json.load(f)["rois"]
    centres = np.array([np.mean(r["corners_world"], axis=0) for r in truth])
    with open(f"{out}/roi2d/placements.json") as f:
        placements = json.load(f)["placements"]
    right = wrong = 0
    for p in placements:
        if not p.get("found_by_front_search"):
            continue
        corners = np.array(p["corners_m"]) @ world_from_model_r.T + world_from_model_t
        distances = np.linalg.norm(centres - corners.mean(axis=0), axis=1)
        k = int(np.argmin(distances))
        good = truth[k]["product"] == names[p["roi_id"]]
        right += good
        wrong += not good
        if show_all or not good:
            width = np.linalg.norm(corners[0] - corners[1])
            height = np.linalg.norm(corners[1] - corners[2])
            print(f"{names[p['roi_id']]:<26} score {p['score']:.3f} {width:.2f} x {height:.2f} m, nearest true front "
                  f"{truth[k]['product']} at {distances[k]:.3f} m: {'right' if good else 'WRONG'}")
    print(f"front search placements: {right} right, {wrong} wrong")


if __name__ == "__main__":
    main()
