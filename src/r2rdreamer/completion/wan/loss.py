"""The weighted flow-matching loss (paper eq. flow_matching).

``L = E || w(q) * (v_theta([x_tau; c], tau, l, r) - (x_1 - x_0)) ||^2`` with
``x_tau = (1 - tau) x_0 + tau x_1``, ``x_0 ~ N(0, I)``, ``tau ~ U(0, 1)`` and
``w(q) = 1 + lambda (1 - q)``: the residual of a latent cell the control video specifies
(``q = 0``) is scaled by ``1 + lambda``, that of a hole (``q = 1``) by 1, so the model is
discouraged from changing what the projection already gives. The weight multiplies the
residual inside the norm, as in the equation, so it enters the squared error squared. The
mean is taken over every element.
"""

from __future__ import annotations

import torch


def loss_weights(q: torch.Tensor, lam: float) -> torch.Tensor:
    """``w(q) = 1 + lambda (1 - q)`` for the latent hole share ``q`` in [0, 1]."""
    return 1.0 + lam * (1.0 - q)


def weighted_flow_matching(v_pred: torch.Tensor, x0: torch.Tensor, x1: torch.Tensor, q: torch.Tensor, lam: float,
                           valid: torch.Tensor | None = None) -> torch.Tensor:
    """The loss of one batch.

    Args:
        v_pred: ``(B, C, T', H', W')`` the model's velocity (paper convention, ``x_1 - x_0``).
        x0, x1: noise and data latents of the same shape; q: ``(B, 1, T', H', W')``.
        lam: ``lambda``; valid: ``(B, 1, T', 1, 1)`` or broadcastable, 0 where the target is
            given (a reference frame), or None.
    """
    err = (v_pred - (x1 - x0)) ** 2 * loss_weights(q, lam) ** 2
    if valid is None:
        return err.mean()
    valid = valid.to(err).expand_as(err)
    return (err * valid).sum() / valid.sum().clamp_min(1.0)


def noised(x1: torch.Tensor, tau: torch.Tensor, generator: torch.Generator | None = None):
    """``(x_0, x_tau)``: noise and the interpolant at ``tau (B,)``."""
    x0 = torch.randn(x1.shape, generator=generator, device=x1.device, dtype=x1.dtype)
    t = tau.view(-1, *([1] * (x1.ndim - 1))).to(x1)
    return x0, (1.0 - t) * x0 + t * x1
