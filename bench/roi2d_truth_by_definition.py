#!/usr/bin/env python3
"""The simulator's true 2D ROI polygons with the ROI definitions' ids (docs/rois.md), as
"manual" polygons for project-rois (issue 8's roi3d.overlap_manual).

  /usr/bin/python3 bench/roi2d_truth_by_definition.py DATA OUT.csv

DATA/groundtruth/roi2d.csv names every placement of a product as its own ROI; results name
ROIs by DATA/references/roi_definitions.json, whose names are the products of
DATA/groundtruth/rois.json (a3d-eval maps the truth the same way, core/eval/roi_definition_ids.h).
"""
import csv
import json
import sys


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    data, out = sys.argv[1:]
    definition_of = {d["name"]: d["id"] for d in json.load(open(f"{data}/references/roi_definitions.json"))["rois"]}
    product_of = {r["id"]: r["product"] for r in json.load(open(f"{data}/groundtruth/rois.json"))["rois"]}
    with open(f"{data}/groundtruth/roi2d.csv") as f, open(out, "w", newline="") as g:
        writer = csv.writer(g)
        writer.writerow(["frame_index", "timestamp_ns", "roi_id", "polygon_px"])
        for row in csv.DictReader(f):
            writer.writerow([row["frame_index"], row["timestamp_ns"],
                             definition_of[product_of[int(row["roi_id"])]], row["polygon_px"]])


if __name__ == "__main__":
    main()
