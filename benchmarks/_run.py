"""One ``r2rdreamer`` command of a benchmark, logged as the exact command line it ran, and the
whole-file writes benchmarks that run side by side share."""

from __future__ import annotations

import os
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


def write_whole(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` as one rename of a temporary sibling, so a reader (another
    benchmark run with the same ``--out``) sees the old file or the new one, never a truncated
    one; the sibling is named by this process, so two writers never share it."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path
