"""How closely a trained Diffusion Policy reproduces its training demo, open loop.

The ladder's first rung (L1) rolls the policy out closed loop. When it fails, this tells
whether the model or the loop is at fault: on the first training episode's own frames (read
with lerobot's ``LeRobotDataset`` exactly as training read them), it samples action chunks and
compares them with the demo's, in the policy's normalised units, under the run's own sampler
and under DDPM with 100 steps. It also feeds the first ``--frames`` frames through
``select_action`` as ``policy eval`` does and reports how far the commanded end-effector
positions are from the demo's (metres).

With ``--scene-episodes K`` (K >= 2, a dataset of several demos) it also asks whether the
policy's chunks follow the scene: on the first ``--batch`` frames of episodes 0 and 1..K-1, it
samples chunks (the same noise) from episode 0's inputs with the other episode's images, and
with the other episode's state, and compares how much each moves the chunk with how much the
two demos' own chunks differ, and with how much another noise draw moves it. On those
episodes' first frames (the arm at one pose, only the objects placed apart) it also checks the
image encoder (``r2rdreamer.policy.diagnose``): the share of its spatial-softmax keypoints at
the feature grid's edge, and how much its output varies over the scenes, against a randomly
initialised encoder of the same configuration.

    .venv/bin/python benchmarks/policy_fit.py RUN [--frames 40] [--batch 16] [--seed 0] [--scene-episodes 8]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
import torch


def sample_chunks(policy, pre, batch, seed: int, scheduler: str | None = None, steps: int | None = None):
    """Sampled action chunks ``(B, n_action_steps, D)`` and the demo's ``(B, n_action_steps, D)``
    for a training batch, both in the policy's normalised units."""
    from diffusers import DDPMScheduler

    from r2rdreamer.policy.validate import observations

    cfg = policy.config
    b = pre(batch)
    obs = observations(policy, b)
    diffusion = policy.diffusion
    saved = diffusion.noise_scheduler, diffusion.num_inference_steps
    if scheduler == "DDPM":
        diffusion.noise_scheduler = DDPMScheduler(num_train_timesteps=cfg.num_train_timesteps,
                                                  beta_schedule=cfg.beta_schedule, beta_start=cfg.beta_start,
                                                  beta_end=cfg.beta_end, clip_sample=cfg.clip_sample,
                                                  prediction_type=cfg.prediction_type)
        diffusion.num_inference_steps = steps
    try:
        torch.manual_seed(seed)
        with torch.no_grad():
            act = diffusion.generate_actions(obs)
    finally:
        diffusion.noise_scheduler, diffusion.num_inference_steps = saved
    return act, demo_chunks(policy, b)


def demo_chunks(policy, b: dict) -> torch.Tensor:
    """The demo's chunks ``(B, n_action_steps, D)`` of a preprocessed batch ``b``: the actions
    the sampled chunk is compared with (normalised units)."""
    start = policy.config.n_obs_steps - 1
    return b["action"][:, start:start + policy.config.n_action_steps]


def sampled_error(policy, pre, batch, scheduler: str | None, steps: int | None, seed: int) -> tuple[float, float]:
    """Mean absolute error of sampled chunks against the demo's, and the demo's mean absolute
    value (normalised units)."""
    act, target = sample_chunks(policy, pre, batch, seed, scheduler, steps)
    return float((act - target).abs().mean()), float(target.abs().mean())


def scene_response(policy, pre, data, episodes, frames: int, seed: int) -> dict[str, float]:
    """How much the sampled chunks on episode 0's first ``frames`` frames move when its images,
    or its state, come from another episode (the same noise), against how much the two demos'
    chunks differ and how much a second noise draw moves them; mean |difference| over the
    episodes 1.. in ``episodes`` (normalised units)."""
    if len(episodes) < 2:
        raise ValueError(f"the scene response needs at least 2 episodes, got {len(episodes)}")
    rows_of = data.base.meta.episodes
    starts = {e: int(rows_of[e]["dataset_from_index"]) for e in episodes}
    n = min(frames, *(int(rows_of[e]["dataset_to_index"]) - starts[e] for e in episodes))  # one batch size

    def first(e: int) -> dict:
        return torch.utils.data.default_collate([data[i] for i in range(starts[e], starts[e] + n)])

    image_keys = list(policy.config.image_features)
    base = first(episodes[0])
    act0, target0 = sample_chunks(policy, pre, base, seed)
    noise = float((sample_chunks(policy, pre, base, seed + 1)[0] - act0).abs().mean())
    rows = []
    for e in episodes[1:]:
        other = first(e)
        images = {**base, **{k: other[k] for k in image_keys}}
        state = {**base, "observation.state": other["observation.state"]}
        rows.append({"demo": float((demo_chunks(policy, pre(other)) - target0).abs().mean()),
                     "images": float((sample_chunks(policy, pre, images, seed)[0] - act0).abs().mean()),
                     "state": float((sample_chunks(policy, pre, state, seed)[0] - act0).abs().mean())})
    return {"demos_differ": float(np.mean([r["demo"] for r in rows])),
            "other_images": float(np.mean([r["images"] for r in rows])),
            "other_state": float(np.mean([r["state"] for r in rows])), "other_noise": noise}


def main() -> None:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from r2rdreamer.core.actions import ActionSpec
    from r2rdreamer.io import open_dataset
    from r2rdreamer.policy.actions import PolicyActions, ReencodedDataset
    from r2rdreamer.policy.diagnose import describe, first_frame_check
    from r2rdreamer.policy.models import delta_timestamps
    from r2rdreamer.policy.rollout import load_run

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scene-episodes", type=int, default=0,
                    help="episodes 0..K-1 for the scene-response check (0: skip it)")
    args = ap.parse_args()
    if args.scene_episodes == 1 or args.scene_episodes < 0:
        ap.error(f"--scene-episodes is 0 (skip) or 2 or more, not {args.scene_episodes}")
    policy, pre, post, meta = load_run(args.run)
    if meta.get("object_state"):  # images: false needs it, so this covers a policy without images too
        ap.error(f"{args.run}: a policy that reads the object state (object_state) is not handled here; this "
                 "script feeds a camera image and the arm's state only")
    root = Path(meta["dataset"])
    ep = open_dataset(root).episode(0)
    actions = PolicyActions.make(ep.action_spec, meta["config"]["rotation"])
    cfg = policy.config
    deltas = delta_timestamps(cfg, dict(cfg.input_features), meta["fps"])
    data = ReencodedDataset(LeRobotDataset(f"local/{root.name}", root=root, delta_timestamps=deltas,
                                           video_backend="pyav"), actions)
    batch = next(iter(torch.utils.data.DataLoader(data, batch_size=args.batch, shuffle=False)))
    own, scale = sampled_error(policy, pre, batch, None, None, args.seed)
    ddpm, _ = sampled_error(policy, pre, batch, "DDPM", 100, args.seed)
    print(f"{args.run}: sampled chunks on the first {args.batch} training frames, mean |error| (normalised; the "
          f"targets' mean |value| is {scale:.2f}): {own:.2f} with the run's sampler ({cfg.noise_scheduler_type} "
          f"{cfg.num_inference_steps or cfg.num_train_timesteps} steps), {ddpm:.2f} with DDPM 100 steps")

    spec = ActionSpec.from_dict(meta["policy_action_spec"])
    T_demo, _ = ep.action_spec.decode(ep.actions)
    torch.manual_seed(args.seed)
    policy.reset()
    errors = []
    for t in range(min(args.frames, ep.num_frames)):
        img = np.asarray(ep.cameras[meta["camera_key"].removeprefix("observation.images.")].rgb[t])
        state = np.concatenate([ep.robot.joint_positions[t], [ep.robot.gripper[t]]]).astype(np.float32)
        obs = {meta["camera_key"]: torch.from_numpy(img).permute(2, 0, 1).float() / 255.0,
               "observation.state": torch.from_numpy(state), "task": meta["instruction"]}
        with torch.inference_mode():
            a = post(policy.select_action(pre(obs)))
        T, _ = spec.decode(a.reshape(1, -1).cpu().numpy())
        errors.append(float(np.linalg.norm(T[0][:3, 3] - T_demo[t][:3, 3])))
    print(f"commanded positions on the demo's first {len(errors)} frames (select_action, as policy eval): "
          f"{100 * min(errors):.0f}-{100 * max(errors):.0f} cm from the demo's, median {100 * np.median(errors):.0f} cm")
    row = {"run": str(args.run), "sampled_error": round(own, 3), "sampled_error_ddpm100": round(ddpm, 3),
           "target_scale": round(scale, 3), "position_error_m": [round(min(errors), 3),
                                                                  round(float(np.median(errors)), 3), round(max(errors), 3)]}
    if args.scene_episodes:
        if data.base.meta.total_episodes < 2:
            ap.error(f"--scene-episodes needs 2 or more episodes; {root} has {data.base.meta.total_episodes}")
        episodes = list(range(min(args.scene_episodes, data.base.meta.total_episodes)))
        response = scene_response(policy, pre, data, episodes, args.batch, args.seed)
        print(f"scene response on the first {args.batch} frames of episode 0 against episodes 1-{episodes[-1]} "
              f"(mean |difference|, normalised): the demos' chunks differ by {response['demos_differ']:.3f}; the "
              f"policy's move by {response['other_images']:.3f} with the other episode's images, "
              f"{response['other_state']:.3f} with its state, {response['other_noise']:.3f} with other noise")
        row["scene_response"] = {k: round(v, 4) for k, v in response.items()}
        row["image_encoder"] = first_frame_check(policy, pre, data, episodes)
        print(describe(row["image_encoder"], f"episodes 0-{episodes[-1]}"))
    print(json.dumps(row))


if __name__ == "__main__":
    main()
