"""Option parsing shared by sub-commands."""

from __future__ import annotations

from r2rdreamer.core.errors import InputError


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    """``"WIDTHxHEIGHT"`` -> ``(width, height)`` in pixels."""
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise InputError(f"expected WIDTHxHEIGHT, got {text!r}", option) from None
    if w <= 0 or h <= 0:
        raise InputError(f"size must be positive, got {text!r}", option)
    return w, h


def parse_episodes(text: str | None, n: int | None = None, option: str = "--episodes") -> list[int] | None:
    """``"0,2,5"`` -> ``[0, 2, 5]`` (None: every episode); with ``n``, each must be in ``0..n-1``."""
    if text is None:
        return None if n is None else list(range(n))
    try:
        out = [int(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"expected comma-separated integers, got {text!r}", option) from None
    bad = [i for i in out if n is not None and not 0 <= i < n]
    if bad:
        raise InputError(f"episode {bad[0]} out of range (the dataset has {n})", option)
    return out
