"""Keep the warnings of the libraries underneath (peft, transformers, lerobot, torch, ...) off the
user's stderr, where the one-line error contract lives: they speak of those libraries' own
deprecations, not of the user's data. ``R2RDREAMER_WARNINGS=1`` shows them again."""

from __future__ import annotations

import os
import warnings

LIBRARIES = r"(peft|transformers|lerobot|torch|torchvision|torchcodec|diffusers|huggingface_hub|datasets|timm|ray|sam2)"


def quiet_library_warnings() -> None:
    """In this process: ignore every warning raised from inside those libraries."""
    if os.environ.get("R2RDREAMER_WARNINGS"):
        return
    warnings.filterwarnings("ignore", module=LIBRARIES + r"(\..*)?$")
