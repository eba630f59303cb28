"""The completion backends by name: ``classical`` (CPU, no weights), ``none`` and ``wan`` (the
learned model), built from their options or from a run config's ``CompletionConfig``. Kept apart
from the interface (``base.py``) so that no backend module imports its own registry."""

from __future__ import annotations

from r2rdreamer.completion.base import Completion, NoCompletion
from r2rdreamer.core.errors import InputError


BACKENDS = ("classical", "none", "wan")


def _refuse_unknown(name: str) -> None:
    if name not in BACKENDS:
        raise InputError(f"unknown completion backend {name!r} ({', '.join(BACKENDS)})", "--completion")


def _require_checkpoint(checkpoint: str | None) -> None:
    if checkpoint is None:
        raise InputError("the wan backend needs a trained checkpoint (--completion-checkpoint DIR or "
                         "completion.wan.checkpoint)", "--completion")


def make_completion(name: str, **options) -> Completion:
    """The backend called ``name``: ``classical`` (CPU, no weights), ``none``, or ``wan`` (the
    learned model; ``checkpoint`` required)."""
    if name == "none":
        return NoCompletion()
    if name == "classical":
        from r2rdreamer.completion.classical import ClassicalCompletion

        return ClassicalCompletion(**options)
    _refuse_unknown(name)
    return _wan(**options)


def _wan(checkpoint: str | None = None, feather: int = 2, steps: int = 20, shift: float = 1.0,
         chunk: int | None = None, color_match: bool = True, device: str = "auto",
         background: bool = True, size: tuple[int, int] | None = None) -> Completion:
    _require_checkpoint(checkpoint)
    from r2rdreamer.completion.wan.backend import WanCompletion
    from r2rdreamer.completion.wan.sample import SamplerConfig

    return WanCompletion(checkpoint, SamplerConfig(steps, shift, color_match), chunk, feather, device, background, size)


def completion_from_config(name: str, config) -> Completion:
    """The backend ``name`` with its options from a ``CompletionConfig``."""
    if name == "classical":
        return make_completion(name, feather=config.feather, inpaint_radius=config.inpaint_radius,
                               max_age=config.max_age)
    if name == "wan":
        w = config.wan
        return make_completion(name, checkpoint=w.checkpoint, feather=config.feather, steps=w.steps, shift=w.shift,
                               chunk=w.chunk, color_match=w.color_match, device=w.device, background=w.background,
                               size=w.size)
    return make_completion(name)


def check_completion(name: str, config) -> None:
    """Refuse a backend ``completion_from_config`` would refuse, without building it (no weights
    are read): an unknown name, wan without a checkpoint, a checkpoint folder that is not one,
    a device that is not there."""
    _refuse_unknown(name)
    if name != "wan":
        return
    from r2rdreamer.completion.wan.checkpoint import check
    from r2rdreamer.utils.device import pick_device

    _require_checkpoint(config.wan.checkpoint)
    check(config.wan.checkpoint)
    pick_device(config.wan.device, "completion.wan.device")
