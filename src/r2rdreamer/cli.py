"""The ``r2rdreamer`` command.

Exit codes: 0 success; 2 bad input or configuration (one line on stderr naming the file or
field, no traceback), or a full disk; 1 internal error (traceback); 130 interrupted. Sub-commands live in
``r2rdreamer.commands``; each module there exposes ``register(subparsers)`` which adds its
parser and sets ``handler``.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import sys
from collections.abc import Sequence

from r2rdreamer import __version__
from r2rdreamer.core.errors import InputError
from r2rdreamer.utils.library_warnings import quiet_library_warnings

COMMAND_MODULES = ("r2rdreamer.commands.dataset", "r2rdreamer.commands.plan", "r2rdreamer.commands.augment",
                   "r2rdreamer.commands.score", "r2rdreamer.commands.sim", "r2rdreamer.commands.demo",
                   "r2rdreamer.commands.completion", "r2rdreamer.commands.segment", "r2rdreamer.commands.depth", "r2rdreamer.commands.policy",
                   "r2rdreamer.commands.calibrate", "r2rdreamer.commands.report")


# no space left, file too large (a file-size limit), quota exceeded: the machine's, not a bug
DISK_FULL = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, like every other bad input
        self.exit(2, f"error: {self.prog}: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="r2rdreamer", description="3D-aware augmentation of RGB-D robot demonstrations.")
    parser.add_argument("--version", action="version", version=f"r2rdreamer {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    quiet_library_warnings()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        if err.errno not in DISK_FULL:
            raise
        where = f" writing {err.filename}" if err.filename else ""
        print(f"error: the disk is full or the file-size limit is reached{where} ({os.strerror(err.errno)}); "
              "nothing half-written was kept: free space and run the same command again", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
