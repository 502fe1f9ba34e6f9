"""JSON results and atomic writes, with no heavy imports (the CLI's ``--json`` uses them).

* :func:`atomic_open` writes under a temporary name in the same folder and renames onto the
  target when the block succeeds, so a failure or Ctrl-C never leaves a truncated file. The
  file gets the mode of a newly created file (``0o666`` less the umask), and an OS error
  (full disk, file-size limit, permission, read-only or busy file system, ``/proc``) is
  raised as :class:`~rassor_pin.exceptions.RassorError` naming the path and the cause.
* :func:`jsonable` turns numpy values into plain JSON types; non-finite floats become
  ``null`` (every JSON output goes through it).
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..exceptions import OutputWriteError, RassorError

__all__ = ["atomic_open", "jsonable", "new_file_mode", "write_error", "write_json"]

_ADVICE = {
    errno.ENOSPC: "the disk is full: free space, or write elsewhere",
    errno.EDQUOT: "the disk quota is exhausted: free space, or write elsewhere",
    errno.EFBIG: "the file-size limit (ulimit -f) is reached: raise it, or write less",
    errno.EACCES: "no permission to write there: choose another folder",
    errno.EPERM: "not permitted to write there: choose another folder",
    errno.EROFS: "a read-only file system: choose another folder",
    errno.EBUSY: "busy (a mount point, or in use): choose another name",
}


def new_file_mode() -> int:
    """The mode of a newly created file: ``0o666`` less the process's umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_error(path: str | Path, exc: OSError) -> OutputWriteError:
    """One line naming the file that could not be written, the cause and what to do."""
    advice = _ADVICE.get(exc.errno or 0)
    why = f"cannot be written ({exc.strerror or exc})" + (f"; {advice}" if advice else "")
    return OutputWriteError(why, path, exc)


@contextlib.contextmanager
def atomic_open(
    path: str | Path, mode: str = "w", newline: str | None = None, parents: bool = False
) -> Iterator[IO[Any]]:
    """Open a file for writing (``mode`` ``"w"``: UTF-8 text, ``"wb"``: binary) under a
    temporary name in the same folder (created first if ``parents``); renamed onto ``path``
    when the block ends without an exception, removed otherwise (module docstring)."""
    path, tmp = Path(path), None
    try:
        if parents:
            path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.fchmod(fd, new_file_mode())
        with os.fdopen(fd, mode, encoding=None if "b" in mode else "utf-8", newline=newline) as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, RassorError):
            raise write_error(path, exc) from exc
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
