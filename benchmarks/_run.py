"""One ``r2rdreamer`` command of a benchmark, logged as the exact command line it ran."""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

EXE = str(Path(sys.executable).with_name("r2rdreamer"))


def run(log: list[str], *args: str) -> str:
    """Run ``r2rdreamer ARGS``, append its command line to ``log``, return its stdout; a
    failure raises ``RuntimeError`` with the end of its stderr."""
    log.append(" ".join(["r2rdreamer", *map(shlex.quote, args)]))
    done = subprocess.run([EXE, *args], capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"r2rdreamer {' '.join(args)} failed:\n{done.stderr[-2000:]}")
    return done.stdout
