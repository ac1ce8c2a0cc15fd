#!/usr/bin/env python3
"""Recall of 2D ROI detections by the true polygon's area (docs/benchmarks.md, issue 8).

  /usr/bin/python3 bench/roi2d_recall_by_area.py DATA DETECTIONS.csv

Truth: DATA/groundtruth/roi2d.csv, each placement mapped to its ROI definition (the
definition named after its product, DATA/references/roi_definitions.json), as a3d-eval does.
A true polygon is found when a detection of the same definition in the same frame overlaps
it with IoU >= 0.5, one detection per true polygon. The IoU here is of the convex hulls
(a3d-eval rasterises the traced true outlines exactly), so counts can differ slightly from
a3d-eval's. Needs numpy only.
"""
import csv
import json
import sys

import numpy as np

AREA_BINS_PX2 = [0, 2000, 5000, 10000, 20000, float("inf")]


def parse_polygon(text):
    return np.array([float(x) for x in text.split()]).reshape(-1, 2)


def area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))


def convex_hull(points):
    pts = sorted(map(tuple, points))
    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    lower, upper = [], []
    for q in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])  # counter-clockwise


def clip(subject, clipper):
    """Sutherland-Hodgman: subject polygon clipped by a counter-clockwise convex clipper."""
    def inside(p, a, b):
        return (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0
    def intersection(p, q, a, b):
        d = (p[0] - q[0]) * (a[1] - b[1]) - (p[1] - q[1]) * (a[0] - b[0])
        if d == 0:
            return p
        t = ((p[0] - a[0]) * (a[1] - b[1]) - (p[1] - a[1]) * (a[0] - b[0])) / d
        return (p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]))
    out = list(map(tuple, subject))
    c = list(map(tuple, clipper))
    for i in range(len(c)):
        a, b = c[i], c[(i + 1) % len(c)]
        points, out = out, []
        if not points:
            break
        s = points[-1]
        for e in points:
            if inside(e, a, b):
                if not inside(s, a, b):
                    out.append(intersection(s, e, a, b))
                out.append(e)
            elif inside(s, a, b):
                out.append(intersection(s, e, a, b))
            s = e
    return np.array(out) if len(out) >= 3 else None


def iou(a, b):
    a, b = convex_hull(a), convex_hull(b)
    if len(a) < 3 or len(b) < 3:
        return 0.0
    inter = clip(a, b)
    inter_area = area(inter) if inter is not None else 0.0
    return inter_area / (area(a) + area(b) - inter_area)


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    data, detections_csv = sys.argv[1:]
    definition_of = {d["name"]: d["id"] for d in json.load(open(f"{data}/references/roi_definitions.json"))["rois"]}
    definition_of_roi = {r["id"]: definition_of[r["product"]] for r in json.load(open(f"{data}/groundtruth/rois.json"))["rois"]}
    truth, detections = {}, {}
    for row in csv.DictReader(open(f"{data}/groundtruth/roi2d.csv")):
        truth.setdefault(int(row["frame_index"]), []).append(
            (definition_of_roi[int(row["roi_id"])], parse_polygon(row["polygon_px"])))
    for row in csv.DictReader(open(detections_csv)):
        detections.setdefault(int(row["frame_index"]), []).append((int(row["roi_id"]), parse_polygon(row["polygon_px"])))
    found = np.zeros(len(AREA_BINS_PX2) - 1)
    total = np.zeros(len(AREA_BINS_PX2) - 1)
    for frame, polygons in truth.items():
        candidates, used = detections.get(frame, []), set()
        for roi, polygon in polygons:
            k = np.searchsorted(AREA_BINS_PX2, area(polygon), side="right") - 1
            total[k] += 1
            best = max(((iou(polygon, p), j) for j, (r, p) in enumerate(candidates) if r == roi and j not in used),
                       default=(0.0, -1))
            if best[0] >= 0.5:
                found[k] += 1
                used.add(best[1])
    for lo, hi, f, t in zip(AREA_BINS_PX2[:-1], AREA_BINS_PX2[1:], found, total):
        print(f"area {lo:>6.0f}-{hi:<8.0f} px2: recall {f / max(t, 1):.3f} ({int(f)} of {int(t)})")


if __name__ == "__main__":
    main()
