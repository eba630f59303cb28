"""An exponential moving average of a model's weights, as Diffusion Policy evaluates with.

The decay warms up as Diffusion Policy's ``EMAModel`` does: ``1 - (1 + step) ** -power``
(``power`` 0.75), capped at ``max_decay``, so early averages forget the random start quickly.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

POWER = 0.75


def ema_decay(step: int, max_decay: float, power: float = POWER) -> float:
    """The decay at optimiser step ``step`` (1-based)."""
    return min(max_decay, max(0.0, 1.0 - (1.0 + step) ** -power))


def float_weights(model: torch.nn.Module) -> tuple[list[str], list[torch.Tensor]]:
    """The names and live tensors of ``model``'s floating-point parameters and buffers (its state
    dict's), the weights an average or a kept copy is made of."""
    state = model.state_dict()
    names = [n for n, t in state.items() if t.is_floating_point()]
    return names, [state[n] for n in names]


@torch.no_grad()
def load_weights(model: torch.nn.Module, names: list[str], weights: list[torch.Tensor]) -> None:
    """Copy ``weights`` into ``model``'s state-dict entries ``names``, in place."""
    state = model.state_dict()
    for n, w in zip(names, weights):
        state[n].copy_(w)


class WeightAverage:
    """The running average of ``model``'s floating-point parameters and buffers."""

    def __init__(self, model: torch.nn.Module, max_decay: float) -> None:
        if not 0.0 < max_decay < 1.0:
            raise ValueError(f"max_decay must be in (0, 1), got {max_decay}")
        self.max_decay = max_decay
        self.names, current = float_weights(model)
        self.shadow = [t.detach().clone() for t in current]
        self.step = 0

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> float:
        """Fold the model's current weights in; returns the decay used."""
        self.step += 1
        d = ema_decay(self.step, self.max_decay)
        state = model.state_dict()
        current = [state[n] for n in self.names]
        torch._foreach_mul_(self.shadow, d)
        torch._foreach_add_(self.shadow, current, alpha=1.0 - d)
        return d

    def copy_to(self, model: torch.nn.Module) -> None:
        """Load the averaged weights into ``model``."""
        load_weights(model, self.names, self.shadow)

    @contextmanager
    def applied(self, model: torch.nn.Module) -> Iterator[torch.nn.Module]:
        """``model`` with the averaged weights for the block, its own weights back after it."""
        own = [t.detach().clone() for t in float_weights(model)[1]]
        self.copy_to(model)
        try:
            yield model
        finally:
            load_weights(model, self.names, own)
