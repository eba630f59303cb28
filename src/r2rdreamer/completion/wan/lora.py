"""LoRA adapters on the DiT's attention projections (diffusers' PEFT integration).

``add_lora`` inserts rank-``r`` adapters whose up-projections start at zero, so the model's
output is unchanged until they are trained; its returned settings go into the checkpoint so
``checkpoint.load`` can rebuild the same adapters before reading their weights.
"""

from __future__ import annotations

from typing import Any

from torch import nn

TARGETS = ("to_q", "to_k", "to_v", "to_out.0")  # self- and cross-attention of every block


def add_lora(transformer: nn.Module, rank: int = 16, alpha: float | None = None,
             targets: tuple[str, ...] | list[str] = TARGETS) -> dict[str, Any]:
    """Add one LoRA adapter to ``transformer`` (a ``WanTransformer3DModel``).

    Returns:
        the adapter's settings ``{"rank", "alpha", "targets"}`` (JSON-able).
    """
    from peft import LoraConfig

    if rank < 1:
        raise ValueError(f"LoRA rank must be >= 1, got {rank}")
    alpha = float(rank if alpha is None else alpha)
    transformer.add_adapter(LoraConfig(r=rank, lora_alpha=alpha, init_lora_weights=True,
                                       target_modules=list(targets)))
    return {"rank": rank, "alpha": alpha, "targets": list(targets)}


def lora_parameters(module: nn.Module) -> list[nn.Parameter]:
    """The adapters' parameters (``lora_A`` / ``lora_B``)."""
    return [p for name, p in module.named_parameters() if "lora_" in name]
