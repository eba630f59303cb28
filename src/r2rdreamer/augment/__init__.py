"""The augment application: run config, per-source jobs, run directory, previews, report, and
the library entry point ``augment(src, out, ...)`` that the CLI, ``demo`` and the benchmarks call.

    from r2rdreamer.augment import augment
"""

from __future__ import annotations

from typing import Any

__all__ = ["AugmentResult", "augment"]


def __getattr__(name: str) -> Any:  # the entry point loads the pipeline; its config alone does not
    if name in __all__:
        from r2rdreamer.augment import api

        return getattr(api, name)
    raise AttributeError(name)
