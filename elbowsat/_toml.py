"""TOML input with one-line errors: scenarios, sweep files, benchmark files and gains files.

Each reader raises its own member of the :class:`~elbowsat.exceptions.ElbowsatError` family, so the
CLI says one line and exits 2 whatever file was bad.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

from elbowsat.exceptions import ElbowsatError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["parse_toml_text", "read_toml_file"]


def parse_toml_text(text: str, origin: str, error: type[ElbowsatError]) -> dict[str, Any]:
    """Parse TOML ``text``.

    Args:
        text: The TOML.
        origin: Where it came from (a path), for the message.
        error: The exception to raise.

    Raises:
        error: On invalid TOML (its parser's message on one line) or nesting too deep to parse.
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{origin} is not valid TOML: {' '.join(str(exc).split())}") from exc
    except RecursionError as exc:
        raise error(f"{origin} is nested too deeply to parse: flatten its arrays and tables") from exc


def read_toml_file(path: str | os.PathLike[str], error: type[ElbowsatError], kind: str) -> dict[str, Any]:
    """Read and parse the TOML file ``path``, a ``kind`` file (``"sweep"``, ``"gains"``, ...).

    Raises:
        error: If the file is missing or unreadable, is not UTF-8 text, or is not valid TOML.
    """
    file = Path(path)
    if not file.is_file():
        raise error(f"{kind} file not found: {file}")
    try:
        text = file.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{file} is not a TOML text file (byte {exc.start} is not UTF-8): give a .toml {kind} file"
        ) from exc
    except OSError as exc:
        raise error(f"cannot read {kind} file {file}: {exc.strerror or exc}") from exc
    return parse_toml_text(text, str(file), error)
