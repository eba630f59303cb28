"""What a policy does, step by step, in one at-source rollout: to see where an L1 failure starts.

Rolls a `policy train` run out once from its first training episode's configuration, as
``policy eval --at-source`` does (the policy's noise seeded by ``--seed``), and prints every
``--every`` control steps: the commanded and measured end-effector positions (world, m), the
gripper command, every object's position and the task's stages and success reason. It runs
``policy eval``'s own trial bookkeeping and policy call (``closed_loop.Episode``,
``policy_actions``), and stops where a trial stops. Each eval trial resets the simulator and
draws its noise from ``seed + i``, so ``--seed i`` retraces trial ``i`` of ``policy eval
--at-source --batch 1`` (seed 0; a larger ``--batch`` gives the trial the same noise, other
rounding): on the hang_cup ``long64`` run, ``--seed 1`` ends where that eval's trial 1 ends.

    .venv/bin/python benchmarks/rollout_trace.py RUN [--seed 1] [--every 6] [--steps N] [--sampler DDIM:10]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--every", type=int, default=6)
    ap.add_argument("--steps", type=int, default=None, help="default: 1.5 x the training episode")
    ap.add_argument("--sampler", default=None, help="as policy eval's --sampler (default: the training one)")
    args = ap.parse_args()
    import r2rdreamer.sim  # noqa: F401  (GL set-up before mujoco)
    from r2rdreamer.core.actions import ActionSpec
    from r2rdreamer.policy.closed_loop import Episode, policy_actions
    from r2rdreamer.policy.rollout import HORIZON_FACTOR, load_run, sim_camera
    from r2rdreamer.policy.sampler import per_trial_noise
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.tasks import make_task

    policy, pre, post, meta = load_run(args.run)
    if meta.get("object_state"):  # images: false needs it, so this covers a policy without images too
        ap.error(f"{args.run}: a policy that reads the object state (object_state) is not handled here; this "
                 "script feeds a camera image and the arm's state only")
    if args.sampler:
        from r2rdreamer.policy.sampler import parse_sampler, set_sampler

        set_sampler(policy, parse_sampler(args.sampler))
    camera, spec_cam = sim_camera(meta, args.run)
    h, w = meta["image_hw"]
    env = TabletopEnv(make_task(meta["task"]), (spec_cam,), (w, h))
    spec = ActionSpec.from_dict(meta.get("policy_action_spec", meta["action_spec"]))
    poses = {k: np.asarray(v, dtype=np.float64) for k, v in meta["source_configuration"].items()}
    torch.set_num_threads(1)  # policy eval's arithmetic: a trial runs on one thread
    torch.manual_seed(args.seed)  # a policy that draws from the global generator (pi0)
    episode = Episode(env, args.seed, poses, None)
    policy.reset()
    try:
        with per_trial_noise(policy, [torch.Generator().manual_seed(args.seed)]):
            for step in range(args.steps or int(HORIZON_FACTOR * meta["max_episode_frames"])):
                T, g = policy_actions(policy, pre, post, spec, meta, [episode.observe(camera)])
                episode.act(T[0], None if g is None else g[0], step)
                if step % args.every == args.every - 1 or episode.result is not None:
                    objects = " ".join(f"{k} {np.round(v[:3, 3], 3)}" for k, v in env.object_poses().items())
                    held = [s for s, ok in env.stages().items() if ok]
                    print(f"{step + 1:4d} cmd {np.round(T[0][:3, 3], 3)} ee {np.round(env.T_world_ee()[:3, 3], 3)} "
                          f"grip {episode.gripper:.2f} | {objects} | stages {held} | {env.success()[1]}", flush=True)
                if episode.result is not None:  # solved with the gripper open: where policy eval stops
                    break
    finally:
        env.close()


if __name__ == "__main__":
    main()
