"""Closed-loop evaluation of a trained policy in the simulator (``r2rdreamer policy eval``).

Each trial resets the task to one of its 32 held-out configurations (``Task.evaluation_set``:
outside every object's source region), then at every control step renders the training camera
at the training resolution, feeds the image, the arm's state (joints + gripper, as the dataset
stores them) and the episode's instruction (pi0's prompt) to the policy, decodes its action with
the policy's action layout (``rot6d`` by default, ``r2rdreamer.policy.actions``) and steps the
simulator. Success is the task's own check on the simulator state at the end; the task's
sub-goals (``Task.stages``, e.g. "onion in the pot", "pot on the stove") are checked every
``closed_loop.STAGE_EVERY`` steps and at the end, and a trial reaches a stage if it held at any
check. Trials run in lockstep blocks that ask the policy together (``closed_loop``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch

from r2rdreamer.core.errors import InputError
from r2rdreamer.policy.closed_loop import Trial, run_block
from r2rdreamer.policy.encoder import load_diffusion
from r2rdreamer.policy.sampler import Sampler, current_sampler, set_sampler
from r2rdreamer.utils.video import write_video

HORIZON_FACTOR = 1.5  # a rollout may take this many times the longest training episode
AT_SOURCE_TRIALS = 10  # seeded rollouts at the training demo's own configuration (--at-source)


def load_run(run: Path):
    """The policy, its processors and ``run.json`` of a ``policy train`` folder."""
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    run = Path(run)
    if not (run / "run.json").is_file() or not (run / "policy").is_dir():
        raise InputError("not a policy run (needs run.json and policy/: write one with `r2rdreamer policy train`)",
                         str(run))
    missing = [f for f in ("config.json", "model.safetensors") if not (run / "policy" / f).is_file()]
    if missing:
        raise InputError(f"a half-made policy run: policy/ has no {' and no '.join(missing)} (an interrupted "
                         "`policy train` or a copy that lost files)", str(run))
    try:
        json.loads((run / "run.json").read_text())["camera_key"]
    except (ValueError, KeyError, TypeError) as err:
        raise InputError(f"run.json is not a policy run's ({type(err).__name__}: {err})", str(run)) from None
    meta = json.loads((run / "run.json").read_text())
    kind = json.loads((run / "policy" / "config.json").read_text())["type"]
    if kind == "diffusion":  # its weights say whether the image encoder was cut
        policy = load_diffusion(run / "policy")
    else:
        policy = get_policy_class(kind).from_pretrained(run / "policy")
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(run / "policy"))
    return policy.eval(), pre, post, meta


def evaluate(run: Path, task_name: str | None = None, trials: int | None = None, videos: int = 2,
             out_dir: Path | None = None, max_steps: int | None = None, seed: int = 0, at_source: bool = False,
             workers: int = 1, sampler: Sampler | None = None, batch: int = 1) -> dict:
    """Roll the policy out on the task's held-out configurations; returns the report (also
    written to ``out_dir/eval.json`` with ``videos`` rollout videos when ``out_dir`` is given).
    Trial ``i`` draws the policy's noise from ``seed + i`` and runs on one thread, in lockstep
    blocks of ``batch`` consecutive trials that ask the policy together
    (``r2rdreamer.policy.closed_loop``): the same run and ``batch`` give the same report, for
    any number of ``workers`` (processes that split the blocks).
    ``at_source``: every trial starts instead from the first training episode's own
    configuration (``trials`` of them, default 10): the memorisation check a working loop of
    observation, action decoding and control passes with one demo. ``sampler``: a Diffusion
    Policy's denoising sampler for this evaluation (default: the one it was trained with,
    ``r2rdreamer.policy.sampler``); the report records the one used."""
    from concurrent.futures import ProcessPoolExecutor
    from functools import partial
    from multiprocessing import get_context

    from r2rdreamer.sim.tasks import TASKS, make_task

    if workers < 1:
        raise InputError(f"must be >= 1, got {workers}", "--workers")
    if batch < 1:
        raise InputError(f"must be >= 1, got {batch}", "--batch")
    loaded = load_run(run)
    if sampler is not None:
        set_sampler(loaded[0], sampler)
    meta = loaded[3]
    sim_camera(meta, run)
    name = task_name or meta.get("task")
    if name not in TASKS:
        raise InputError(f"unknown task {name!r} (tasks: {', '.join(TASKS)})", "--task")
    task = make_task(name)
    if at_source:
        source = meta.get("source_configuration")
        if not source:
            raise InputError("run.json records no source configuration (trained on a dataset without simulator "
                             "provenance, or by an older version)", str(run))
        configs = [{k: np.asarray(v, dtype=np.float64) for k, v in source.items()}] * (trials or AT_SOURCE_TRIALS)
    else:
        configs = task.evaluation_set()[: trials or None]
    limit = max_steps or int(HORIZON_FACTOR * meta["max_episode_frames"])
    jobs = list(enumerate(configs))
    common = dict(limit=limit, seed=seed, out_dir=out_dir, videos=videos, sampler=sampler, batch=batch)
    blocks = [jobs[j:j + batch] for j in range(0, len(jobs), batch)]
    workers = min(workers, len(blocks)) or 1
    if workers == 1:
        results, stage_names = run_trials(run, name, jobs, loaded=loaded, **common)
    else:  # whole blocks per process, so a block's trials are the same whatever the worker count
        shares = [[job for block in blocks[k::workers] for job in block] for k in range(workers)]
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            parts = list(pool.map(partial(run_trials, run, name, **common), shares))
        results = sorted((r for part, _ in parts for r in part), key=lambda r: r.index)
        stage_names = parts[0][1]
    successes = sum(r.success for r in results)
    report = {"task": name, "run": str(run), "configurations": "source" if at_source else "held-out",
              "trials": len(results), "successes": successes,
              "success_rate": successes / max(len(results), 1), "max_steps": limit, "seed": seed,
              "device": str(loaded[0].config.device),
              "sampler": used.to_dict() if (used := current_sampler(loaded[0])) else None, "batch": batch,
              "moved": {o: sum(o in r.moved for r in results) for o in (ob.name for ob in task.objects)},
              "lifted": {o: sum(o in r.lifted for r in results) for o in (ob.name for ob in task.objects)},
              "stages": {s: sum(s in r.stages for r in results) for s in stage_names},
              "first_grasp": first_grasp_summary(results),
              "per_trial": [r.to_dict() for r in results]}
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        (Path(out_dir) / "eval.json").write_text(json.dumps(report, indent=1))
    return report


def first_grasp_summary(results: list[Trial]) -> dict:
    """How many trials closed the gripper, and their first closes' distances from the expert's
    first grasp (m: min, median, max; None when none closed), split into the distance in the
    table's plane (``xy_error_m``) and the height above it (``z_offset_m``, signed: + is above)."""
    closed = [r for r in results if r.grasp_error_m is not None]

    def spread(values: list[float]) -> list[float] | None:
        return [round(float(f(values)), 4) for f in (np.min, np.median, np.max)] if values else None

    return {"closed": len(closed), "trials": len(results), "error_m": spread([r.grasp_error_m for r in closed]),
            "xy_error_m": spread([float(np.hypot(*r.grasp_offset[:2])) for r in closed if r.grasp_offset]),
            "z_offset_m": spread([r.grasp_offset[2] for r in closed if r.grasp_offset])}


def sim_camera(meta: dict, run: Path):
    """The policy's camera name and the simulator's camera of that name."""
    from r2rdreamer.sim.world import CAMERAS

    camera = meta["camera_key"].removeprefix("observation.images.")
    specs = [c for c in CAMERAS if c.name == camera]
    if not specs:
        raise InputError(f"the policy sees camera {camera!r}, which the simulator does not have", str(run))
    return camera, specs[0]


def run_trials(run: Path, task_name: str, jobs: list[tuple[int, dict]], limit: int, seed: int,
               out_dir: Path | None, videos: int, loaded=None, sampler: Sampler | None = None,
               batch: int = 1) -> tuple[list[Trial], list[str]]:
    """The trials ``jobs`` (index, initial object poses) of one process, in blocks of ``batch``
    consecutive ones (``closed_loop.run_block``), trial ``i`` seeded by ``seed + i``, on one
    thread, sampled with ``sampler`` (default: the policy's own); returns them and the task's
    stage names. Trials with an index below ``videos`` write ``out_dir/rollout_<index>.mp4``."""
    import r2rdreamer.sim  # noqa: F401  (GL set-up before mujoco)
    from r2rdreamer.core.actions import ActionSpec
    from r2rdreamer.sim.env import TabletopEnv
    from r2rdreamer.sim.tasks import make_task

    policy, pre, post, meta = loaded or load_run(run)
    if sampler is not None:
        set_sampler(policy, sampler)
    camera, spec_cam = sim_camera(meta, run)
    h, w = meta["image_hw"]
    envs = [TabletopEnv(make_task(task_name), (spec_cam,), (w, h)) for _ in range(min(batch, len(jobs)))]
    spec = ActionSpec.from_dict(meta.get("policy_action_spec", meta["action_spec"]))
    threads, results = torch.get_num_threads(), []
    torch.set_num_threads(1)  # the same arithmetic whichever process runs a trial
    try:
        for j in range(0, len(jobs), batch):
            block = jobs[j:j + batch]
            frames = {i: [] for i, _ in block if out_dir is not None and i < videos}
            results += run_block(envs, policy, pre, post, spec, meta, camera, block, limit, seed, frames)
            for i, shown in frames.items():
                write_video(Path(out_dir) / f"rollout_{i:02d}.mp4", shown, meta["fps"])
        stage_names = list(envs[0].stages())  # the names, in the task's order, do not depend on the state
    finally:
        for env in envs:
            env.close()
        torch.set_num_threads(threads)
    return results, stage_names
