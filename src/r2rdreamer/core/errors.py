"""Error types shared by every stage.

``InputError`` is the one exception that means *the user's input or configuration is
wrong*: the CLI prints its message on one line and exits with code 2. Anything else that
escapes is an internal error (exit 1, traceback).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class InputError(ValueError):
    """Bad input or configuration.

    Args:
        message: what is wrong, phrased for the user.
        where: the file and/or field it concerns (e.g. ``"data/demo.hdf5: cameras.front.K"``).
    """

    def __init__(self, message: str, where: str | None = None) -> None:
        self.message = message
        self.where = where
        super().__init__(self.__str__())

    def __str__(self) -> str:
        text = f"{self.where}: {self.message}" if self.where else self.message
        return " ".join(text.split())  # always one line

    def located(self, prefix: str | Path) -> "InputError":
        """Return a copy whose location is prefixed by ``prefix`` (a file or parent field)."""
        prefix, where = str(prefix), self.where
        if where and (where == prefix or where.startswith(f"{prefix}: ")):
            return InputError(self.message, where)  # already located there: name it once
        root = prefix.split(": ", 1)[0].rstrip("/")
        if root and where and where.startswith(f"{root}/"):
            where = where[len(root) + 1:]  # a file under the prefix's folder: named relative to it
        where = f"{prefix}: {where}" if where else prefix
        return InputError(self.message, where)


@contextmanager
def input_context(prefix: str | Path) -> Iterator[None]:
    """Prefix the location of every ``InputError`` raised inside the block with ``prefix``."""
    try:
        yield
    except InputError as err:
        raise err.located(prefix) from None
