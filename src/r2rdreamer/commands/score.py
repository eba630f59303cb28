"""``r2rdreamer score``: compare an augmented dataset with ground-truth renders of the same
episodes (e.g. ``r2rdreamer sim replay AUG --render TRUTH``).

Per episode and overall: PSNR / SSIM of the control video against the truth on the pixels it
knows (projection accuracy), and of the completed video against the truth inside the unknown
pixels (completion quality) and over the whole frame (what the policy sees; the figure that
compares settings whose hole masks differ). Needs the run written with ``--save-control``: its
``control/`` dataset holds the control video and, as a lossless mask, the unknown pixels.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from r2rdreamer.augment.render import HOLE
from r2rdreamer.completion.metrics import masked_mse, psnr_from_sse, ssim_map
from r2rdreamer.core.errors import InputError
from r2rdreamer.io import open_dataset
from r2rdreamer.io.base import atomic_output


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("score", help="PSNR/SSIM of an augmented dataset against ground-truth renders")
    p.add_argument("dataset", type=Path, help="an augment run directory written with --save-control (or its dataset/)")
    p.add_argument("--truth", type=Path, required=True, help="ground truth of the same episodes")
    p.add_argument("--camera", default=None, help="camera to score (default: the first)")
    p.add_argument("--out", type=Path, required=True, help="report JSON")
    p.set_defaults(handler=run_score)


class _Acc:
    def __init__(self) -> None:
        self.sse = {"known": 0.0, "holes": 0.0, "frame": 0.0}
        self.n = {"known": 0, "holes": 0, "frame": 0}
        self.ssim = {"known": [0.0, 0], "holes": [0.0, 0], "frame": [0.0, 0]}

    def add(self, region: str, out: np.ndarray, truth: np.ndarray, mask: np.ndarray,
            ssim: np.ndarray | None = None) -> None:
        """``ssim``: ``ssim_map(out, truth)`` when the caller has it already."""
        sse, n = masked_mse(out, truth, mask)
        self.sse[region] += sse
        self.n[region] += n
        if mask.any():
            s = (ssim_map(out, truth) if ssim is None else ssim)[mask]
            self.ssim[region][0] += float(s.sum())
            self.ssim[region][1] += int(s.size)

    def merge(self, other: "_Acc") -> None:
        for r in self.sse:
            self.sse[r] += other.sse[r]
            self.n[r] += other.n[r]
            self.ssim[r][0] += other.ssim[r][0]
            self.ssim[r][1] += other.ssim[r][1]

    def summary(self) -> dict[str, float]:
        out = {}
        for r, name in (("known", "control_known"), ("holes", "completed_holes"), ("frame", "completed_frame")):
            out[f"{name}_psnr"] = psnr_from_sse(self.sse[r], self.n[r])
            out[f"{name}_ssim"] = self.ssim[r][0] / self.ssim[r][1] if self.ssim[r][1] else float("nan")
        out["hole_fraction"] = self.n["holes"] / max(1, self.n["holes"] + self.n["known"])
        return out


def _run_paths(path: Path) -> tuple[Path, Path]:
    """The augmented dataset and its control dataset, from the run directory or its dataset/."""
    root = path.parent if path.name == "dataset" and (path.parent / "dataset").is_dir() else path
    dataset, control = root / "dataset", root / "control"
    if not dataset.exists():
        raise InputError("is not an augment run directory (no dataset/)", str(path))
    if not control.exists():
        raise InputError("has no control/ dataset (the control video and hole mask): augment with --save-control",
                         str(root))
    return dataset, control


def run_score(args: argparse.Namespace) -> int:
    dataset, control_path = _run_paths(args.dataset)
    aug, controls, truth = open_dataset(dataset), open_dataset(control_path), open_dataset(args.truth)
    truths = {truth.episode(i).episode_id: i for i in range(len(truth))}
    if len(controls) != len(aug):
        raise InputError(f"holds {len(controls)} episodes, the dataset {len(aug)}", str(control_path))
    total, rows = _Acc(), []
    for i in range(len(aug)):
        ep, ctl = aug.episode(i), controls.episode(i)
        cam = args.camera or next(iter(ep.cameras))
        if ctl.episode_id != ep.episode_id or cam not in ctl.cameras or ctl.cameras[cam].masks is None:
            raise InputError(f"episode {i} is not {ep.episode_id}'s control video with its hole mask",
                             str(control_path))
        if ep.episode_id not in truths:
            raise InputError(f"no episode {ep.episode_id!r} in the ground truth", str(args.truth))
        gt = truth.episode(truths[ep.episode_id])
        if cam not in gt.cameras or gt.cameras[cam].num_frames != ep.num_frames:
            raise InputError(f"camera {cam!r} missing or of another length", f"{args.truth}: episode {ep.episode_id}")
        acc = _Acc()
        control = ctl.cameras[cam]
        for t in range(ep.num_frames):
            target = np.asarray(gt.cameras[cam].rgb[t])
            unknown = control.mask(t) == HOLE
            acc.add("known", np.asarray(control.rgb[t]), target, ~unknown)
            out = np.asarray(ep.cameras[cam].rgb[t])
            ssim = ssim_map(out, target)
            acc.add("holes", out, target, unknown, ssim)
            acc.add("frame", out, target, np.ones_like(unknown), ssim)
        total.merge(acc)
        rows.append({"episode_id": ep.episode_id, **acc.summary()})
    report = {"episodes": len(rows), "overall": total.summary(), "per_episode": rows}
    with atomic_output(args.out, overwrite=True) as tmp:
        tmp.write_text(json.dumps(report, indent=1))
    o = report["overall"]
    print(f"scored {len(rows)} episodes: control on known pixels {o['control_known_psnr']:.2f} dB / SSIM "
          f"{o['control_known_ssim']:.3f}; completed in holes {o['completed_holes_psnr']:.2f} dB / SSIM "
          f"{o['completed_holes_ssim']:.3f} ({100 * o['hole_fraction']:.1f}% of pixels) -> {args.out}")
    return 0
