"""The denoising sampler of a trained Diffusion Policy, chosen at evaluation time.

A Diffusion Policy learns to predict the noise of its training schedule (``num_train_timesteps``
steps of ``beta_schedule``); how a chunk is sampled from it is a separate choice. DDPM walks the
schedule with fresh noise at each step; DDIM takes a few deterministic steps along the same
schedule, and Diffusion Policy's authors run their real robots with DDIM and 10 or so steps,
a tenth of DDPM's cost. ``set_sampler`` swaps the sampler of a loaded policy without touching
its weights or its training schedule, so one trained run can be evaluated under either.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import torch

from r2rdreamer.core.errors import InputError

SAMPLERS = ("DDPM", "DDIM")


@dataclass(frozen=True)
class Sampler:
    """A sampler: its ``kind`` (one of ``SAMPLERS``) and its number of denoising ``steps``."""

    kind: str
    steps: int

    def to_dict(self) -> dict:
        return {"type": self.kind, "steps": self.steps}


def parse_sampler(text: str, field: str = "--sampler") -> Sampler:
    """``"DDIM:10"`` (kind and steps, the kind case-insensitive) -> ``Sampler``; a bad kind or a
    step count that is not a positive integer raises ``InputError`` naming ``field``."""
    kind, _, steps = text.partition(":")
    kind = kind.strip().upper()
    if kind not in SAMPLERS or not steps.strip().isdigit() or int(steps) < 1:
        raise InputError(f"must be KIND:STEPS with KIND one of {', '.join(SAMPLERS)} and STEPS >= 1 "
                         f"(e.g. DDIM:10), got {text!r}", field)
    return Sampler(kind, int(steps))


def current_sampler(policy) -> Sampler | None:
    """The sampler a loaded Diffusion Policy uses now; None for a policy without one (pi0)."""
    model = getattr(policy, "diffusion", None)
    if model is None:
        return None
    return Sampler(type(model.noise_scheduler).__name__.removesuffix("Scheduler").upper(),
                   int(model.num_inference_steps))


def set_sampler(policy, sampler: Sampler, field: str = "--sampler") -> Sampler:
    """Make a loaded lerobot Diffusion Policy sample with ``sampler``, on the schedule it was
    trained with (the same betas, clipping and prediction type); returns the sampler now in use.
    Raises ``InputError`` naming ``field`` for a policy that is not a Diffusion Policy, or for
    more steps than its training schedule has."""
    from lerobot.policies.diffusion.modeling_diffusion import _make_noise_scheduler

    model = getattr(policy, "diffusion", None)
    if model is None:
        raise InputError(f"only a Diffusion Policy has a denoising sampler; this run's policy is "
                         f"{type(policy).__name__}", field)
    config = policy.config
    if sampler.steps > config.num_train_timesteps:
        raise InputError(f"{sampler.steps} steps, more than the {config.num_train_timesteps} of the schedule the "
                         "policy was trained with", field)
    model.noise_scheduler = _make_noise_scheduler(
        sampler.kind, num_train_timesteps=config.num_train_timesteps, beta_start=config.beta_start,
        beta_end=config.beta_end, beta_schedule=config.beta_schedule, clip_sample=config.clip_sample,
        clip_sample_range=config.clip_sample_range, prediction_type=config.prediction_type)
    model.num_inference_steps = sampler.steps
    config.noise_scheduler_type, config.num_inference_steps = sampler.kind, sampler.steps
    return current_sampler(policy)


@contextmanager
def per_trial_noise(policy, generators: list[torch.Generator]):
    """Within the block, a loaded Diffusion Policy draws row ``i`` of every sampled chunk's noise
    (the starting noise and each denoising step's) from ``generators[i]`` alone, so a trial's
    chunks do not depend on which other trials share its batch. A generator seeded with ``s``
    draws what ``torch.manual_seed(s)`` makes the global generator draw, so a batch of one
    samples exactly what lerobot's own ``conditional_sample`` does after that seed. A policy
    without a denoising sampler (pi0) is left as it is (it draws from the global generator)."""
    from diffusers.utils.torch_utils import randn_tensor

    model = getattr(policy, "diffusion", None)
    if model is None:
        yield
        return

    def conditional_sample(batch_size: int, global_cond=None, generator=None, noise=None):
        if batch_size != len(generators):
            raise ValueError(f"a batch of {batch_size} for {len(generators)} generators")
        param = next(model.parameters())
        shape = (batch_size, model.config.horizon, model.config.action_feature.shape[0])
        sample = noise if noise is not None else randn_tensor(shape, generator=generators, dtype=param.dtype,
                                                              device=param.device)
        model.noise_scheduler.set_timesteps(model.num_inference_steps)
        for t in model.noise_scheduler.timesteps:
            eps = model.unet(sample, torch.full(sample.shape[:1], t, dtype=torch.long, device=sample.device),
                             global_cond=global_cond)
            sample = model.noise_scheduler.step(eps, t, sample, generator=generators).prev_sample
        return sample

    model.conditional_sample = conditional_sample
    try:
        yield
    finally:
        del model.conditional_sample  # the class's own method again
