"""Option parsing shared by sub-commands."""

from __future__ import annotations

from r2rdreamer.errors import InputError


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    """``"WIDTHxHEIGHT"`` -> ``(width, height)`` in pixels."""
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise InputError(f"expected WIDTHxHEIGHT, got {text!r}", option) from None
    if w <= 0 or h <= 0:
        raise InputError(f"size must be positive, got {text!r}", option)
    return w, h
