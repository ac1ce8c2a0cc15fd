#!/usr/bin/python3
"""The peer for bench/fusion_bench: Open3D's ScalableTSDFVolume (Debian's python3-open3d,
0.16) integrating an RGB-D folder with Open3D trajectory.log poses, at the same voxel size
and truncation. Prints one JSON object: integration ms per frame (images read beforehand, so
only the fusion is timed, as in fusion_bench), mesh extraction seconds, vertex and triangle
counts; writes the mesh with --out-mesh.

  /usr/bin/python3 bench/fusion_peer.py --scan ../shared/data/rgbd/livingroom1_micro \\
      [--voxel-size-m 0.01] [--truncation-m 0.04] [--max-depth-m 4.0] [--out-mesh peer.ply]

Runs with the system Python (/usr/bin/python3), where Debian installs open3d and numpy.
"""
import argparse
import json
import os
import statistics
import sys
import time

import numpy as np
import open3d as o3d


def read_trajectory_log(path):
    """Open3D's trajectory.log: per frame a metadata line, then 4 rows of camera-to-world."""
    with open(path) as f:
        lines = [line.split() for line in f if line.strip()]
    if len(lines) % 5:
        sys.exit(f"{path}: {len(lines)} lines is not a multiple of 5 (metadata + 4x4 per pose)")
    return [np.array([[float(x) for x in row] for row in lines[i + 1:i + 5]]) for i in range(0, len(lines), 5)]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scan", required=True, help="folder with image/ (colour) and depth/ (16-bit mm PNG)")
    parser.add_argument("--trajectory", help="Open3D trajectory.log (default: SCAN/open3d_trajectory.log)")
    parser.add_argument("--voxel-size-m", type=float, default=0.01)
    parser.add_argument("--truncation-m", type=float, default=0.04)
    parser.add_argument("--max-depth-m", type=float, default=4.0)
    parser.add_argument("--depth-scale", type=float, default=1000.0, help="depth units per metre")
    parser.add_argument("--fx", type=float, default=525.0)
    parser.add_argument("--fy", type=float, default=525.0)
    parser.add_argument("--cx", type=float, default=319.5)
    parser.add_argument("--cy", type=float, default=239.5)
    parser.add_argument("--out-mesh", help="write the extracted mesh here (PLY)")
    args = parser.parse_args()

    colour_dir, depth_dir = os.path.join(args.scan, "image"), os.path.join(args.scan, "depth")
    colours, depths = sorted(os.listdir(colour_dir)), sorted(os.listdir(depth_dir))
    poses = read_trajectory_log(args.trajectory or os.path.join(args.scan, "open3d_trajectory.log"))
    if not (len(colours) == len(depths) == len(poses)):
        sys.exit(f"{len(colours)} colour images, {len(depths)} depth images and {len(poses)} poses differ")
    width, height = 640, 480
    intrinsic = o3d.camera.PinholeCameraIntrinsic(width, height, args.fx, args.fy, args.cx, args.cy)
    volume = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=args.voxel_size_m, sdf_trunc=args.truncation_m,
        color_type=o3d.pipelines.integration.TSDFVolumeColorType.RGB8)
    integrate_ms = []
    for colour_name, depth_name, world_from_camera in zip(colours, depths, poses):
        colour = o3d.io.read_image(os.path.join(colour_dir, colour_name))
        depth = o3d.io.read_image(os.path.join(depth_dir, depth_name))
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            colour, depth, depth_scale=args.depth_scale, depth_trunc=args.max_depth_m,
            convert_rgb_to_intensity=False)
        start = time.perf_counter()
        volume.integrate(rgbd, intrinsic, np.linalg.inv(world_from_camera))
        integrate_ms.append(1000 * (time.perf_counter() - start))
    start = time.perf_counter()
    mesh = volume.extract_triangle_mesh()
    extract_s = time.perf_counter() - start
    if args.out_mesh:
        o3d.io.write_triangle_mesh(args.out_mesh, mesh, write_ascii=False)
    print(json.dumps({
        "peer": f"Open3D {o3d.__version__} ScalableTSDFVolume",
        "threads": os.cpu_count(),  # Open3D integrates with OpenMP on every core
        "frames_integrated": len(integrate_ms),
        "voxel_size_m": args.voxel_size_m,
        "truncation_m": args.truncation_m,
        "integrate_ms_per_frame_median": statistics.median(integrate_ms),
        "integrate_ms_per_frame_mean": statistics.fmean(integrate_ms),
        "extract_s": extract_s,
        "vertices": len(mesh.vertices),
        "faces": len(mesh.triangles),
    }, indent=2))


if __name__ == "__main__":
    main()
