"""Train lerobot's Diffusion Policy or pi0 on one of our LeRobot datasets, as a lerobot user would.

The dataset is read with lerobot's own ``LeRobotDataset`` (frames at the policy's
``observation_delta_indices`` / ``action_delta_indices``), the policy is lerobot's
``DiffusionPolicy`` or ``PI0Policy`` with its pre/post-processors (normalisation from the
dataset's stats; ``r2rdreamer.policy.models``), and
the run folder is what lerobot writes (``policy/``: config, weights, processors) plus
``run.json`` (what ``policy eval`` needs: camera, image size, the dataset's and the policy's
action layouts, episode length),
``log.jsonl`` and ``loss.png``.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from r2rdreamer.core.errors import InputError
from r2rdreamer.utils.device import pick_device
from r2rdreamer.utils.plots import loss_plot
from r2rdreamer.policy import checkpoint
from r2rdreamer.policy.actions import PolicyActions, ReencodedDataset, floor_spread, read_actions
from r2rdreamer.policy.config import POLICY_TYPES, PolicyTrainConfig
from r2rdreamer.policy.ema import WeightAverage, float_weights, load_weights
from r2rdreamer.policy.frames import FrameCache
from r2rdreamer.policy.models import build_policy, delta_timestamps
from r2rdreamer.policy.object_state import OBJECT_STATE_KEY, WithObjectState, episode_object_states
from r2rdreamer.policy.objects import ObjectTeacher, object_targets
from r2rdreamer.policy.validate import BestHeldOut, HeldOutLoss

IMAGE_PREFIX = "observation.images."
STATE_KEY = "observation.state"
FRAMES_DIR = ".frames"  # the decoded-frame cache, inside the run's staging folder while training


def _features(root: Path, camera: str | None):
    from lerobot.configs.types import FeatureType
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
    from lerobot.utils.feature_utils import dataset_to_policy_features

    meta = LeRobotDatasetMetadata(f"local/{root.name}", root=root)
    features = dataset_to_policy_features(meta.features)
    cameras = [k for k in features if k.startswith(IMAGE_PREFIX)]
    if not cameras:
        raise InputError("has no camera feature (observation.images.*) to train on", str(root))
    key = IMAGE_PREFIX + camera if camera else cameras[0]
    if key not in features:
        raise InputError(f"no camera {key!r} (have {', '.join(cameras)})", "--camera")
    if STATE_KEY not in features or "action" not in features:
        raise InputError("needs observation.state and action features", str(root))
    if not meta.stats or STATE_KEY not in meta.stats:
        raise InputError(f"meta/stats.json is missing or has no {STATE_KEY} entry (the policy normalises by it); "
                         "rewrite the dataset with `r2rdreamer convert SRC DST --format lerobot`", str(root))
    inputs = {k: features[k] for k in (key, STATE_KEY)}
    outputs = {k: f for k, f in features.items() if f.type is FeatureType.ACTION}
    return meta, key, inputs, outputs


def object_state_feature(size: int):
    """lerobot's feature of the ``size`` object-state values (an environment state)."""
    from lerobot.configs.types import FeatureType, PolicyFeature

    return PolicyFeature(type=FeatureType.ENV, shape=(size,))


def policy_image_hw(image_hw: tuple[int, int], config: PolicyTrainConfig) -> tuple[int, int]:
    """The ``(height, width)`` the policy sees of the camera's ``image_hw`` images: the whole
    image, or ``config.image_crop``'s window, which must lie inside it."""
    if config.image_crop is None:
        return tuple(image_hw)
    top, left, h, w = config.image_crop
    if top + h > image_hw[0] or left + w > image_hw[1]:
        raise InputError(f"{config.image_crop} (top, left, height, width) reaches outside the camera's "
                         f"{image_hw[1]}x{image_hw[0]} images", "image_crop")
    return h, w


def noisy_state(batch: dict, std: float) -> dict:
    """The preprocessed batch with Gaussian noise of ``std`` on ``observation.state`` (normalised
    units), drawn from torch's global generator (seeded, and restored on resume); ``std`` 0: as is."""
    if std == 0 or STATE_KEY not in batch:
        return batch
    state = batch[STATE_KEY]
    return {**batch, STATE_KEY: state + std * torch.randn_like(state)}


def image_check(policy, pre, data, log: Callable[[str], None], episodes: int = 5) -> dict | None:
    """The trained image encoder against a fresh one on the first frames of up to ``episodes``
    episodes (``r2rdreamer.policy.diagnose``), logged; None for pi0 or a one-episode dataset."""
    from r2rdreamer.policy.diagnose import describe, first_frame_check

    count = min(episodes, data.base.meta.total_episodes)
    if policy.config.type != "diffusion" or count < 2:
        return None
    check = first_frame_check(policy, pre, data, range(count))
    log(describe(check, f"{count} episodes"))
    return check


def saved_weights(policy: torch.nn.Module, ema: WeightAverage | None) -> tuple[list[str], list[torch.Tensor]]:
    """The state-dict names and tensors a run is saved from: the EMA's when there is one, else the
    policy's own floating-point ones."""
    return (ema.names, ema.shadow) if ema is not None else float_weights(policy)


def lr_schedule(opt: torch.optim.Optimizer, config: PolicyTrainConfig):
    """``config.lr_schedule`` over ``config.steps`` (None: constant)."""
    if config.lr_schedule == "constant":
        return None
    from diffusers.optimization import get_scheduler

    return get_scheduler("cosine", opt, num_warmup_steps=min(config.warmup_steps, config.steps // 4),
                         num_training_steps=config.steps)


def train_policy(dataset: Path, out: Path, config: PolicyTrainConfig, log: Callable[[str], None] = print,
                 validation: Path | None = None) -> Path:
    """Train (``config.steps`` or ``config.minutes``); returns the run folder ``out``.

    The training state is saved every ``config.save_every`` steps in ``.OUT.partial/``; called
    again with the same dataset and settings, it resumes there (``r2rdreamer.policy.checkpoint``).
    ``validation``: a LeRobot dataset of held-out demos of the same task (Diffusion Policy), whose
    denoising loss on the EMA weights is logged every ``save_every`` steps and at the end
    (``r2rdreamer.policy.validate.HeldOutLoss``; ``run.json``'s ``validation``), and which
    ``config.patience`` and ``config.keep_best`` stop the training by and save the weights of."""
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from r2rdreamer.io import open_dataset

    dataset, out = Path(dataset), Path(out)
    if not (dataset / "meta" / "info.json").is_file():
        raise InputError("not a LeRobot dataset (no meta/info.json); policy training reads LeRobot datasets: "
                         "convert this one with `r2rdreamer convert SRC DST --format lerobot`", str(dataset))
    if out.exists():
        raise InputError("already exists", str(out))
    tmp = out.with_name(f".{out.name}.partial")
    if validation is not None and POLICY_TYPES[config.preset] != "diffusion":
        raise InputError(f"a held-out dataset is scored for Diffusion Policy, not {config.preset}", "--val")
    for name in ("patience", "keep_best"):
        if validation is None and getattr(config, name):
            raise InputError("needs held-out demos to score (policy train --val HELDOUT)", name)
    if validation is not None and Path(validation).resolve() == dataset.resolve():
        raise InputError("is the training dataset itself; give demos the training does not hold", str(validation))
    key = checkpoint.training_key(dataset, config, validation)
    saved = checkpoint.load(tmp, key)  # a killed run of this training (None: a fresh start)
    first = open_dataset(dataset).episode(0)  # our reader's checks first: a damaged file gets its own message
    meta, key_camera, inputs, outputs = _features(dataset, config.camera)
    device = pick_device(config.device)
    image_hw = tuple(inputs[key_camera].shape[1:])
    seen_hw = policy_image_hw(image_hw, config)
    if config.images:
        inputs = {**inputs, key_camera: replace(inputs[key_camera], shape=(3, *seen_hw))}
    else:
        inputs = {STATE_KEY: inputs[STATE_KEY]}
    read_inputs = inputs  # the dataset's own columns the samples read (the object state is added to them)
    actions = PolicyActions.make(first.action_spec, config.rotation)
    outputs = {k: replace(f, shape=(actions.policy.size,)) if k == "action" else f for k, f in outputs.items()}
    stats = {**meta.stats, "action": actions.stats(read_actions(dataset))}
    stats.update({k: floor_spread(stats[k], config.min_range) for k in (STATE_KEY, "action")})
    states = episode_object_states(dataset) if config.object_state else None  # refused before anything is written
    if states is not None:
        inputs = {**inputs, OBJECT_STATE_KEY: object_state_feature(states.values.shape[1])}
        stats[OBJECT_STATE_KEY] = states.stats()
    built = build_policy(config, inputs, outputs, seen_hw, stats, device)
    policy, pre, post, opt = built.policy, built.pre, built.post, built.optimizer
    objects = object_targets(dataset) if config.object_loss else None  # refused before anything is written
    fps = meta.fps
    deltas = delta_timestamps(policy.config, read_inputs, fps)
    held = None
    if validation is not None:  # read and checked before anything is written
        layout = {"action_spec": first.action_spec.to_dict(), "config": {"rotation": config.rotation},
                  "images": config.images, "camera_key": key_camera, "fps": fps,
                  "object_state": states.summary() if states is not None else None}
        held = HeldOutLoss(policy, layout, validation, seed=config.seed)
    if saved is None:
        shutil.rmtree(tmp, ignore_errors=True)
    shutil.rmtree(tmp / FRAMES_DIR, ignore_errors=True)
    tmp.mkdir(parents=True, exist_ok=True)
    base = LeRobotDataset(f"local/{dataset.name}", root=dataset, delta_timestamps=deltas, video_backend="pyav")
    # the camera's video decoded once, not per sample (and not at all for a policy without images)
    FrameCache(base, tmp / FRAMES_DIR, keys={key_camera} if config.images else set()).install()
    data = ReencodedDataset(base, actions)
    if states is not None:
        data = WithObjectState(data, states, policy.config.n_obs_steps)
    order = torch.Generator().manual_seed(config.seed)
    loader = torch.utils.data.DataLoader(data, batch_size=config.batch, shuffle=True, drop_last=len(data) > config.batch,
                                         generator=order, num_workers=0)
    teacher = ObjectTeacher.make(objects, policy, opt, config.object_loss) if objects is not None else None
    trained = teacher.bundle(policy) if teacher else policy  # what a checkpoint holds: the head too
    schedule = lr_schedule(opt, config)
    ema = WeightAverage(policy, config.ema) if config.ema else None
    resumed = checkpoint.restore(saved, trained, opt, schedule, ema) if saved is not None else None
    if resumed is not None:
        log(f"resuming at step {resumed.step} from {tmp / checkpoint.STATE_FILE}")
    step, losses = (resumed.step, list(resumed.losses)) if resumed else (0, [])
    scored = list(resumed.validation) if resumed else []  # [step, held-out loss]
    best = BestHeldOut(config.patience, config.keep_best) if held is not None else None
    if best is not None and resumed is not None and resumed.best is not None:
        best.load(resumed.best)
    resumed_at, before = (resumed.step, resumed.seconds) if resumed else (None, 0.0)
    t0 = time.perf_counter()

    def late() -> bool:
        return config.minutes is not None and time.perf_counter() - t0 > 60 * config.minutes

    while step < config.steps and not late() and not (best is not None and best.exhausted):
        if resumed is not None:  # the interrupted epoch again, in the same order, without its done batches
            order.set_state(resumed.epoch_rng)
        epoch_rng, done = order.get_state(), resumed.batches if resumed else 0
        batches = iter(loader)
        for _ in zip(range(done), batches):
            pass
        if resumed is not None:
            checkpoint.set_rng(resumed)
            resumed = None
        for batch in batches:
            loss, _ = policy.forward(noisy_state(pre(batch), config.state_noise))
            denoising = float(loss.detach())  # the logged loss: the same figure with or without object_loss
            if teacher is not None:
                loss = loss + teacher.loss(batch)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(trained.parameters(), built.clip_norm)
            opt.step()
            if schedule is not None:
                schedule.step()
            if ema is not None:
                ema.update(policy)
            losses.append(denoising)
            step, done = step + 1, done + 1
            stop = step >= config.steps or late()
            if held is not None and (step % config.save_every == 0 or stop):
                scored.append([step, held(policy, pre, ema)])
                best.offer(step, scored[-1][1], saved_weights(policy, ema)[1])
                stop = stop or best.exhausted
            if step % config.save_every == 0 and not stop:
                progress = checkpoint.Progress(step, done, epoch_rng, losses, **checkpoint.rng_now(device),
                                               seconds=before + time.perf_counter() - t0, validation=scored,
                                               best=best.state() if best is not None else None)
                checkpoint.save(tmp, key, progress, trained, opt, schedule, ema)
            if step % config.save_every == 0 or stop:
                extra = f", object loss {np.mean(teacher.losses[-config.save_every:]):.4f}" if teacher else ""
                extra += f", held-out loss {scored[-1][1]:.4f}" if held is not None else ""
                log(f"step {step}: loss {np.mean(losses[-config.save_every:]):.4f}{extra} ({time.perf_counter() - t0:.0f} s)")
            if stop:
                break
    if teacher is not None:
        teacher.close()
    if ema is not None:  # the averaged weights are the policy
        ema.copy_to(policy)
    if best is not None and best.weights is not None:  # keep_best: the weights of the lowest held-out loss
        load_weights(policy, saved_weights(policy, ema)[0], best.weights)
        log(f"kept the weights of step {best.step} (held-out loss {best.loss:.4f})")
    policy.save_pretrained(tmp / "policy")
    pre.save_pretrained(tmp / "policy")
    post.save_pretrained(tmp / "policy")
    # after the save: a diagnostic never costs the weights
    encoder = image_check(policy, pre, data, log) if config.images else None
    from r2rdreamer.sim.provenance import has_sim_block, start_state

    start = start_state(first) if has_sim_block(first.provenance.extra) else None
    task = start.task if start else None
    lengths = list(meta.episodes["length"]) if meta.episodes is not None else [first.num_frames]
    tail = np.mean(losses[-max(1, len(losses) // 10):]) if losses else float("nan")
    run = {"dataset": str(dataset.resolve()), "policy": policy.config.type, "camera_key": key_camera, "image_hw": list(image_hw), "fps": fps,
           "task": task, "instruction": first.task, "action_spec": first.action_spec.to_dict(),
           "policy_action_spec": actions.policy.to_dict(),
           "max_episode_frames": int(max(lengths)), "steps": step,
           "seconds": round(before + time.perf_counter() - t0, 1),  # every process's loop, up to its checkpoint
           "resumed_at_step": resumed_at,
           "episodes": len(lengths), "frames": int(sum(lengths)),
           "epochs": round(step * config.batch / max(1, int(sum(lengths))), 2),
           "final_loss": round(float(tail), 5),  # mean over the last tenth of the steps
           "source_configuration": {k: v.tolist() for k, v in start.poses.items()} if start else None,  # eval --at-source
           "images": config.images, "object_state": states.summary() if states is not None else None,
           "image_encoder": encoder, "object_loss": teacher.summary() if teacher else None,
           "validation": {**held.summary(), "losses": scored, **best.summary(),
                          "stopped_at": step if best.exhausted else None} if held is not None else None,
           "config": asdict(config)}
    (tmp / "run.json").write_text(json.dumps(run, indent=1, default=list))
    (tmp / "log.jsonl").write_text("".join(json.dumps({"step": i + 1, "loss": v}) + "\n" for i, v in enumerate(losses)))
    loss_plot(losses, tmp / "loss.png", held_out=scored if held is not None else None,
              kept=best.step if best is not None and best.weights is not None else None)
    shutil.rmtree(tmp / FRAMES_DIR)
    (tmp / checkpoint.STATE_FILE).unlink(missing_ok=True)
    tmp.rename(out)
    return out
