"""Reading the project's TOML files with errors that name the file and what was wrong."""

from __future__ import annotations

import os
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


def load_toml(
    path: str | os.PathLike[str],
    parse: Callable[[dict], T],
    error: type[ValueError],
    what: str,
) -> T:
    """``parse`` of the TOML file at ``path``; ``error`` (naming the file, and ``what`` it is
    when it cannot be read) if the file is unreadable, not TOML, or ``parse`` refuses it."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as failure:
        raise error(f"cannot read the {what} {path}: {failure}") from failure
    except tomllib.TOMLDecodeError as failure:
        raise error(f"{path} is not valid TOML: {failure}") from failure
    try:
        return parse(data)
    except error as failure:
        raise error(f"{path}: {failure}") from failure
