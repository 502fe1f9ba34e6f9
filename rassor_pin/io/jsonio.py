"""JSON results and atomic writes, with no heavy imports (the CLI's ``--json`` uses them).

* :func:`atomic_open` writes under a temporary name in the same folder and renames onto the
  target when the block succeeds, so a failure or Ctrl-C never leaves a truncated file.
* :func:`jsonable` turns numpy values into plain JSON types; non-finite floats become
  ``null`` (every JSON output goes through it).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = ["atomic_open", "jsonable", "write_json"]


@contextlib.contextmanager
def atomic_open(path: str | Path, newline: str | None = None) -> Iterator[IO[str]]:
    """Open a text file for writing under a temporary name in the same folder; renamed onto
    ``path`` when the block ends without an exception, removed otherwise."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline=newline) as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def jsonable(value: Any) -> Any:
    """Plain JSON types: numpy → Python, non-finite floats → ``None`` (for every JSON output)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: str | Path, obj: Any) -> None:
    """``obj`` as indented JSON (non-finite floats as ``null``), atomically."""
    with atomic_open(path) as fh:
        fh.write(json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n")
