"""``r2rdreamer calibrate``: refine each camera's extrinsics from the arm (``perception.calibrate``)
and write the corrected calibration, a file ``--calibration`` takes."""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from r2rdreamer.augment.limits import check_out_path
from r2rdreamer.commands.dataset import _source_options, open_source
from r2rdreamer.commands.options import parse_episodes
from r2rdreamer.core.errors import InputError
from r2rdreamer.io.base import atomic_output


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="refine the cameras' extrinsics by aligning the arm's model with measured depth")
    p.add_argument("src", type=Path)
    _source_options(p)
    p.add_argument("--out", type=Path, required=True, help="the corrected calibration (YAML, for --calibration)")
    p.add_argument("--camera", default=None, help="comma-separated cameras (default: every camera with depth)")
    p.add_argument("--episodes", default=None, help="comma-separated episode indices (default: all)")
    p.add_argument("--frames", type=int, default=24, help="frames spread over the episodes")
    p.add_argument("--focal", action="store_true",
                   help="refine the focal length too (fx and fy by one factor; principal point kept)")
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(handler=run_calibrate)


def run_calibrate(args: argparse.Namespace) -> int:
    from r2rdreamer.perception.calibrate import refine_extrinsics
    from r2rdreamer.robot.model import robot_model

    check_out_path(args.out, args.src)
    if args.out.exists() and not args.overwrite:
        raise InputError("already exists (use --overwrite)", str(args.out))
    if args.frames < 2:
        raise InputError("must be at least 2", "--frames")
    reader = open_source(args, args.src)
    episodes = [reader.episode(i) for i in parse_episodes(args.episodes, len(reader))]
    first = episodes[0]
    names = args.camera.split(",") if args.camera else [n for n, c in first.cameras.items() if c.depth is not None]
    if not names:
        raise InputError("no camera has depth: calibration aligns the arm's model with measured depth", str(args.src))
    robot = robot_model(first.robot.description)
    cameras = {}
    for name in names:
        c = refine_extrinsics(episodes, robot, name, args.frames, where=str(args.src), focal=args.focal)
        w, h = first.cameras[name].image_size
        cameras[name] = {"K": c.K_after.tolist(), "T_world_cam": c.T_world_cam_after.tolist(), "width": w, "height": h}
        focal = f", focal {100 * c.focal_change:+.2f}%" if args.focal else ""
        print(f"{name}: arm depth residual {1000 * c.residual_before_m:.2f} mm -> {1000 * c.residual_after_m:.2f} mm; "
              f"correction {1000 * c.translation_m:.1f} mm, {c.rotation_deg:.2f} deg{focal} ({c.points} points, "
              f"{c.frames} frames)")
    with atomic_output(args.out, overwrite=args.overwrite) as tmp:
        tmp.write_text(yaml.safe_dump({"cameras": cameras}, sort_keys=False))
    print(f"wrote {args.out}: pass it with --calibration to inspect, augment, plan, segment")
    return 0
