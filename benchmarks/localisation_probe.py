"""Can the policy's image encoder find the objects at a given image size? A supervised probe.

Diffusion Policy has to read where the objects are from the image. This probe asks the same
encoder the ``cpu`` preset trains (lerobot's ``DiffusionRgbEncoder``: ResNet-18 with group norm,
spatial-softmax keypoints, the preset's crop) the question directly: regress every object's
world-frame (x, y) from a camera's first frame (``--camera``, the front one by default) with a
linear head, by plain supervised training. Training images: ``--train`` configurations drawn
over the task's workspace (seeds ``TRAIN_SEED_BASE + 10000 * --seed + i``, disjoint from the
evaluation seeds; not the baseline demos' own draws); test images: the task's 32 held-out
evaluation configurations. Each ``--sizes`` entry trains the same model for the same steps on
the same configurations rendered at that size. Printed per size: the held-out (x, y) error per
object in cm (median, 90th percentile), the median error along world x and along world y
(the front camera sees x foreshortened), against the error of always answering the training
mean (the same run); the median error on its own training images (how well it fits them);
and the seconds the training took. Objects that look alike (the same geoms) are named: nothing
in the image says which is which, so their errors include that; ``--order-look-alikes`` labels
each such pair by y instead (the one at the smaller y first). ``--window Z_TOP`` cuts every
image to the window that holds the workspace up to ``Z_TOP`` metres (``benchmarks/_window.py``;
what ``policy train``'s ``image_crop`` would be given). ``--crop`` sets the encoder's own crop:
``random`` in training and centre at inference (the policy's default), ``centre`` always, or
``none`` (the whole image); a policy gets the same through its ``overrides`` (``CROPS``).
``--train-dataset PATH`` trains on a dataset's scenes instead (each episode's first frame and
initial object poses; an augmented dataset's edited scenes), tested on the same simulator
renders; ``--resize WxH`` resizes every image as ``policy train``'s ``image_resize`` does.
``--arm approach`` renders the training scenes with the arm moved over a random movable object
(``approach``) in all but a quarter of them, and labels each scene with where the objects are when
its frame is taken: an encoder taught so has seen the arm in view, as the policy's frames show it.
``--test-dataset PATH`` tests on a dataset's episodes instead of the held-out set, at each one's
first frame or, with ``--test-frame grasp``, its last frame before the first grasp: the arm is
then in view over the first object, which the pretraining scenes (the arm at home) never show.

The headline, fixed before any result: the median held-out error over all objects, per size.
The policy's denoising loss is a weaker teacher than direct regression, so an encoder that
cannot localise here will not localise inside the policy; one that can says the fault is in
the policy's training, not the pixels.

    .venv/bin/python benchmarks/localisation_probe.py [--task build_bridge] [--sizes 64x64,128x128]
        [--train 400] [--steps 1000] [--batch 32] [--seed 0] [--threads 1] [--order-look-alikes]
        [--encoder-stages N] [--window Z_TOP] [--camera front] [--crop random]
        [--train-dataset PATH] [--arm home|approach] [--test-dataset PATH] [--test-frame start|grasp] [--resize WxH] [--out FILE.json] [--save-encoder FILE.safetensors]
        [--frozen-encoder FILE_OR_RUN]

``--frozen-encoder PATH`` asks whether an encoder already trained (an encoder file, or a ``policy
train`` run's first image encoder, as ``encoder_weights`` reads them) still carries where the
objects are: the encoder is loaded and kept fixed (inference mode, its centre crop), and only the
linear head is fitted to its features on the training scenes, by least squares; ``--steps`` and
``--batch`` are not used. A policy's encoder sees images standardised by its dataset's statistics,
the probe by its own training images' (per channel): a small shift, not the same input.

``--save-encoder`` keeps the trained encoder (without its head) as a file ``policy train``'s
``encoder_weights`` starts a policy from: an encoder taught where the objects are on many
workspace scenes, rendered apart from any demo and from the evaluation set, that every cell of a
task can share, as Diffusion Policy's pretrained backbones are shared.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

import r2rdreamer.sim  # noqa: F401  (sets up MuJoCo rendering before mujoco loads)
from r2rdreamer.policy.config import PolicyTrainConfig
from r2rdreamer.policy.encoder import cut_encoder
from r2rdreamer.policy.encoder_weights import GRID, read_encoder, save_encoder
from r2rdreamer.policy.models import diffusion_config
from r2rdreamer.sim.env import TabletopEnv
from r2rdreamer.sim.tasks import make_task

from _window import camera_named, encoder_resize, workspace_window  # benchmarks/ is on the path when run as a script

# --crop: the policy's overrides for each choice (random in training and centre at inference is
# Diffusion Policy's; ``centre`` crops the same window always; ``none`` sees the whole image)
CROPS = {"random": {}, "centre": {"crop_is_random": False}, "none": {"crop_shape": None}}
TRAIN_SEED_BASE = 500_000  # workspace draws for the probe's training set (the evaluation set has its own seeds)
ARM_SEED = 1  # --arm approach: the arm's draws, a stream apart from the scenes' (seeded by --seed too)
ARM_HOME_SHARE = 0.25  # --arm approach: the share of training scenes that keep the arm at home (a policy's first frames)
APPROACH_XY_M = 0.05  # --arm approach: how far from the object, in world x and y, the arm may end
APPROACH_Z_M = (0.03, 0.25)  # --arm approach: how high above the object's origin it ends


def render_set(task, configurations: list[dict[str, np.ndarray]], size: tuple[int, int],
               camera: str = "front", arm_rng: np.random.Generator | None = None
               ) -> tuple[np.ndarray, list[dict[str, np.ndarray]]]:
    """``camera``'s frame per configuration, ``uint8 (N, H, W, 3)``, and every object's pose when
    it was taken. The arm at home; with ``arm_rng``, moved over an object first in all but
    ``ARM_HOME_SHARE`` of the scenes (``approach``), so the poses may differ from the
    configurations' where the arm pushed an object."""
    env = TabletopEnv(task, (camera_named(camera),), size)
    try:
        frames, seen = [], []
        for poses in configurations:
            env.reset(poses)
            if arm_rng is not None and arm_rng.random() >= ARM_HOME_SHARE:
                approach(env, task, arm_rng)
            frames.append(env.observe(with_depth=False, with_masks=False)[camera][0].copy())
            seen.append(env.object_poses())
        return np.stack(frames), seen
    finally:
        env.close()


def approach(env: TabletopEnv, task, rng: np.random.Generator, control_steps: int = 8) -> None:
    """Move the arm from home towards a random point over a random movable object (within
    ``APPROACH_XY_M`` of it in world x and y, ``APPROACH_Z_M`` above its origin), turned about
    world z by up to 90 degrees, its gripper open or closed at random, in ``control_steps`` of the
    task's control period: the views a policy has on its way to a grasp."""
    from scipy.spatial.transform import Rotation, Slerp

    movable = [o for o in task.objects if not o.fixture] or list(task.objects)
    target_obj = movable[int(rng.integers(len(movable)))]
    T_start = env.T_world_ee()
    goal = env.object_pose(target_obj.name)[:3, 3] + np.array(
        [rng.uniform(-APPROACH_XY_M, APPROACH_XY_M), rng.uniform(-APPROACH_XY_M, APPROACH_XY_M), rng.uniform(*APPROACH_Z_M)])
    R_goal = Rotation.from_euler("z", rng.uniform(-np.pi / 2, np.pi / 2)) * Rotation.from_matrix(T_start[:3, :3])
    turn = Slerp([0.0, 1.0], Rotation.concatenate([Rotation.from_matrix(T_start[:3, :3]), R_goal]))
    gripper = float(rng.integers(2))
    for k in range(1, control_steps + 1):
        a = k / control_steps
        T = np.eye(4)
        T[:3, :3] = turn(a).as_matrix()
        T[:3, 3] = (1 - a) * T_start[:3, 3] + a * goal
        env.step(T, gripper)


def dataset_set(path: Path, camera: str, count: int | None,
                at: str = "start") -> tuple[list[dict[str, np.ndarray]], np.ndarray]:
    """The initial object poses and one ``camera`` frame each, ``uint8 (N, H, W, 3)``, of the first
    ``count`` (None: every) episodes of a dataset with simulator provenance (an augmented one's
    poses with their edit applied). ``at``: ``start``, the first frame (the arm at home), or
    ``grasp``, the last frame before the first gripper close (the arm over the first object, which
    has not moved yet, so the initial poses still hold)."""
    from r2rdreamer.io import open_dataset
    from r2rdreamer.policy.objects import first_grasp
    from r2rdreamer.sim.coverage import dataset_placements

    poses = dataset_placements(path)[:count]
    reader = open_dataset(path)
    frames = []
    for i in range(len(poses)):
        episode = reader.episode(i)
        t = 0 if at == "start" else max(first_grasp(episode.actions[:, -1]) - 1, 0)
        frames.append(np.asarray(episode.cameras[camera].rgb[t]))
    return poses, np.stack(frames)


def targets(task, configurations: list[dict[str, np.ndarray]], order_look_alikes: bool = False) -> np.ndarray:
    """Every object's world-frame (x, y) in metres, ``(N, 2 * objects)``, in the task's object order.
    ``order_look_alikes``: within each look-alike pair, the first slot holds the one at the smaller y
    (a label the image can give)."""
    rows = []
    for poses in configurations:
        poses = task.by_position(poses) if order_look_alikes else poses
        rows.append([v for o in task.objects for v in poses[o.name][:2, 3]])
    return np.array(rows)


class Probe(torch.nn.Module):
    """The policy's image encoder with a linear head onto the standardised object positions."""

    def __init__(self, size: tuple[int, int], outputs: int, stages: int | None = None,
                 crop: str = "random") -> None:
        super().__init__()
        from lerobot.configs.types import FeatureType, PolicyFeature
        from lerobot.policies.diffusion.modeling_diffusion import DiffusionRgbEncoder

        w, h = size
        inputs = {"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(7,)),
                  "observation.images.front": PolicyFeature(type=FeatureType.VISUAL, shape=(3, h, w))}
        action = {"action": PolicyFeature(type=FeatureType.ACTION, shape=(7,))}
        cfg = diffusion_config(inputs, action, (h, w), PolicyTrainConfig(preset="cpu", overrides=CROPS[crop]), "cpu")
        self.encoder = DiffusionRgbEncoder(cfg)
        if stages is not None:  # the shallower encoder of policy train's encoder_stages
            cut_encoder(self.encoder, stages, cfg)
        self.head = torch.nn.Linear(self.encoder.feature_dim, outputs)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(images))


def as_tensors(images: np.ndarray, test_images: np.ndarray) -> tuple[torch.Tensor, ...]:
    """``uint8 (N, H, W, 3)`` training and test images as ``float (N, 3, H, W)`` in [0, 1], and the
    training images' per-channel mean and std ``(1, 3, 1, 1)`` both are standardised by."""
    x = torch.from_numpy(images).permute(0, 3, 1, 2).float() / 255.0
    xt = torch.from_numpy(test_images).permute(0, 3, 1, 2).float() / 255.0
    return x, xt, x.mean((0, 2, 3), keepdim=True), x.std((0, 2, 3), keepdim=True)


def probe(images: np.ndarray, y: np.ndarray, test_images: np.ndarray, steps: int, batch: int,
          seed: int, stages: int | None = None, crop: str = "random",
          save: Path | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Train on ``images`` -> ``y`` (metres); the predictions (metres) on ``test_images`` and on
    ``images`` themselves (how well it fits its training set), and the seconds. ``save``: also
    write the trained encoder there (``r2rdreamer.policy.encoder_weights``; the head is dropped)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    x, xt, mean, std = as_tensors(images, test_images)
    y_mean, y_std = y.mean(0), y.std(0) + 1e-6
    yn = torch.from_numpy((y - y_mean) / y_std).float()
    model = Probe((images.shape[2], images.shape[1]), y.shape[1], stages, crop)
    opt = torch.optim.AdamW(model.parameters(), lr=3e-4, weight_decay=1e-6)
    model.train()
    t0 = time.perf_counter()
    for _ in range(steps):
        idx = torch.from_numpy(rng.integers(0, len(x), batch))
        loss = torch.nn.functional.mse_loss(model((x[idx] - mean) / std), yn[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    seconds = time.perf_counter() - t0
    model.eval()
    with torch.no_grad():
        pred = model((xt - mean) / std).numpy()
        fit = model((x - mean) / std).numpy()
    if save is not None:
        save_encoder(model.encoder, save)
    return pred * y_std + y_mean, fit * y_std + y_mean, seconds


def readout(images: np.ndarray, y: np.ndarray, test_images: np.ndarray, weights: Path,
            crop: str = "random") -> tuple[np.ndarray, np.ndarray, float]:
    """A fixed encoder's linear readout: the encoder of ``weights`` (a file or a run) maps
    ``images`` to features, a least-squares head maps them to ``y`` (metres); its predictions
    (metres) on ``test_images`` and on ``images``, and the seconds the fit took."""
    state, stages = read_encoder(weights)
    x, xt, mean, std = as_tensors(images, test_images)
    model = Probe((images.shape[2], images.shape[1]), y.shape[1], stages, crop)
    model.encoder.load_state_dict({**state, GRID: model.encoder.state_dict()[GRID]}, strict=True)
    model.eval()
    t0 = time.perf_counter()
    with torch.no_grad():
        f, ft = (torch.cat([model.encoder((a[i:i + 256] - mean) / std) for i in range(0, len(a), 256)]).double().numpy()
                 for a in (x, xt))
    design = lambda a: np.hstack([a, np.ones((len(a), 1))])  # noqa: E731
    w = np.linalg.lstsq(design(f), y, rcond=None)[0]
    return design(ft) @ w, design(f) @ w, time.perf_counter() - t0


def errors_cm(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per configuration and object, the (x, y) distance in cm, ``(N, objects)``."""
    d = (pred - truth).reshape(len(truth), -1, 2)
    return 100.0 * np.linalg.norm(d, axis=-1)


def axis_errors_cm(pred: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """The median absolute error along world x and along world y over every configuration and
    object, in cm (the front camera sees x foreshortened, so the two differ)."""
    d = 100.0 * np.abs(pred - truth).reshape(len(truth), -1, 2)
    return {"x": float(np.median(d[..., 0])), "y": float(np.median(d[..., 1]))}


def swapped_share(pair: tuple[str, str], configurations: list[dict[str, np.ndarray]]) -> float:
    """The share of configurations where the pair's first object lies at the larger world y."""
    return float(np.mean([poses[pair[0]][1, 3] > poses[pair[1]][1, 3] for poses in configurations]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="build_bridge")
    ap.add_argument("--sizes", default="64x64,128x128")
    ap.add_argument("--train", type=int, default=400, help="training configurations over the workspace")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--order-look-alikes", action="store_true",
                    help="label each look-alike pair by y (the smaller y first) instead of by name")
    ap.add_argument("--encoder-stages", type=int, choices=(1, 2, 3, 4),
                    help="cut the encoder after this many residual stages (policy train's encoder_stages)")
    ap.add_argument("--window", type=float, metavar="Z_TOP",
                    help="cut the images to the window holding the workspace up to Z_TOP metres")
    ap.add_argument("--crop", choices=tuple(CROPS), default="random",
                    help="the encoder's crop: random in training (the policy's default), always centre, or none")
    ap.add_argument("--camera", default="front", help="the simulator camera to probe (front, side, high, low)")
    ap.add_argument("--train-dataset", type=Path,
                    help="train on the first frames and initial object poses of this dataset's episodes "
                         "(an augmented one: its edited scenes), the first --train of them")
    ap.add_argument("--arm", choices=("home", "approach"), default="home",
                    help="the arm in the training scenes: at home, or moved over an object in most of them")
    ap.add_argument("--test-dataset", type=Path,
                    help="test on this dataset's episodes instead of the held-out set (their initial object poses)")
    ap.add_argument("--test-frame", choices=("start", "grasp"), default="start",
                    help="--test-dataset's frame per episode: the first, or the last before the first grasp")
    ap.add_argument("--resize", metavar="WxH", help="resize every image to this size (policy train's image_resize)")
    ap.add_argument("--out", type=Path, help="also write the figures to this JSON file")
    ap.add_argument("--frozen-encoder", type=Path, metavar="PATH",
                    help="keep this encoder (a file or a policy train run) fixed and fit only a linear head to it")
    ap.add_argument("--save-encoder", type=Path, metavar="FILE.safetensors",
                    help="write the trained encoder (one --sizes entry only) for policy train's encoder_weights")
    args = ap.parse_args()
    if args.save_encoder is not None and "," in args.sizes:
        raise SystemExit("--save-encoder keeps one encoder: give one --sizes entry")
    if args.frozen_encoder is not None and (args.save_encoder is not None or args.encoder_stages is not None):
        raise SystemExit("--frozen-encoder brings its own stages and is not trained: drop --encoder-stages and --save-encoder")
    if args.arm != "home" and args.train_dataset is not None:
        raise SystemExit("--arm moves the arm in rendered scenes: it does not apply to --train-dataset's frames")
    torch.set_num_threads(args.threads)
    task = make_task(args.task)
    if args.train_dataset is not None:
        train, dataset_images = dataset_set(args.train_dataset, args.camera, args.train)
        args.train = len(train)
    else:
        train = [task.sample_poses(np.random.default_rng(TRAIN_SEED_BASE + args.seed * 10_000 + i), "workspace")
                 for i in range(args.train)]
    if args.test_dataset is not None:
        test, test_dataset_images = dataset_set(args.test_dataset, args.camera, None, args.test_frame)
    else:
        test = task.evaluation_set()
    y, y_test = targets(task, train, args.order_look_alikes), targets(task, test, args.order_look_alikes)
    names = [o.name for o in task.objects]
    baseline = errors_cm(np.broadcast_to(y.mean(0), y_test.shape), y_test)
    rows = {"task": args.task, "order_look_alikes": args.order_look_alikes, "train": args.train, "test": len(test),
            "steps": args.steps, "batch": args.batch, "seed": args.seed, "threads": args.threads, "objects": names,
            "encoder_stages": args.encoder_stages, "window_z_top": args.window, "camera": args.camera,
            "crop": args.crop, "train_dataset": str(args.train_dataset) if args.train_dataset else None,
            "resize": args.resize, "arm": args.arm,
            "test_dataset": str(args.test_dataset) if args.test_dataset else None, "test_frame": args.test_frame,
            "frozen_encoder": str(args.frozen_encoder) if args.frozen_encoder else None,
            "mean_predictor_cm": {"median": float(np.median(baseline)), "p90": float(np.percentile(baseline, 90))},
            "sizes": {}}
    print(f"{args.task}, {args.camera} camera: {args.train} workspace configurations to train on, the {len(test)} held-out ones to test; "
          f"{args.steps} steps at batch {args.batch}, {args.threads} thread(s)")
    print(f"always the training mean: median {np.median(baseline):.1f} cm, p90 {np.percentile(baseline, 90):.1f} cm")
    rows["look_alikes"] = []
    for pair in task.look_alikes():  # their labels are not in the image: the head can only learn their mean
        rows["look_alikes"].append({"pair": list(pair), "first_at_larger_y": {
            "train": swapped_share(pair, train), "test": swapped_share(pair, test)}})
        print(f"{pair[0]} and {pair[1]} look alike; {pair[0]} lies at the larger y in "
              f"{swapped_share(pair, train):.0%} of the training and {swapped_share(pair, test):.0%} of the held-out "
              "configurations")
    print()
    print("| size | median error (cm) | p90 (cm) | median \\|dx\\| | median \\|dy\\| | "
          + " | ".join(f"{n} median" for n in names) + " | fit on its training set | train s |")
    print("|---|---|---|---|---|" + "---|" * len(names) + "---|---|")
    for text in args.sizes.split(","):
        size = tuple(int(v) for v in text.lower().split("x"))
        if args.test_dataset is None:
            test_images = render_set(task, test, size, args.camera)[0]
        elif test_dataset_images.shape[1:3] != (size[1], size[0]):
            raise SystemExit(f"--test-dataset's images are {test_dataset_images.shape[2]}x{test_dataset_images.shape[1]}, "
                             f"not {text}: give that size to --sizes")
        else:
            test_images = test_dataset_images
        if args.train_dataset is None:
            arm_rng = np.random.default_rng((args.seed, ARM_SEED)) if args.arm == "approach" else None
            images, seen = render_set(task, train, size, args.camera, arm_rng)
            y = targets(task, seen, args.order_look_alikes)  # where the objects were when the frame was taken
        elif dataset_images.shape[1:3] != (size[1], size[0]):
            raise SystemExit(f"--train-dataset's images are {dataset_images.shape[2]}x{dataset_images.shape[1]}, "
                             f"not {text}: give that size to --sizes")
        else:
            images = dataset_images
        if args.window is not None:
            top, left, h, w = workspace_window(task, camera_named(args.camera), size, args.window)
            images, test_images = (a[:, top:top + h, left:left + w].copy() for a in (images, test_images))
            text = f"{text} window {[top, left, h, w]}"
        if args.resize is not None:
            to = tuple(int(v) for v in args.resize.lower().split("x"))
            images, test_images = (encoder_resize(a, to).round().astype(np.uint8) for a in (images, test_images))
            text = f"{text} resized to {args.resize}"
        if args.frozen_encoder is not None:
            try:
                pred, fit, seconds = readout(images, y, test_images, args.frozen_encoder, args.crop)
            except (ValueError, RuntimeError) as err:
                raise SystemExit(f"--frozen-encoder: {str(err).splitlines()[0]}") from None
        else:
            pred, fit, seconds = probe(images, y, test_images, args.steps, args.batch, args.seed, args.encoder_stages,
                                       args.crop, args.save_encoder)
        err = errors_cm(pred, y_test)
        per = {n: float(np.median(err[:, i])) for i, n in enumerate(names)}
        axes = axis_errors_cm(pred, y_test)
        fit_cm = float(np.median(errors_cm(fit, y)))
        rows["sizes"][text] = {"median_cm": float(np.median(err)), "p90_cm": float(np.percentile(err, 90)),
                               "train_fit_median_cm": fit_cm,
                               "axis_median_cm": axes, "per_object_median_cm": per, "train_s": round(seconds, 1)}
        print(f"| {text} | {np.median(err):.1f} | {np.percentile(err, 90):.1f} | {axes['x']:.1f} | {axes['y']:.1f} | "
              + " | ".join(f"{per[n]:.1f}" for n in names) + f" | {fit_cm:.1f} | {seconds:.0f} |", flush=True)
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
