"""What is wrong with a path that should name a regular file (no Pinocchio, no numpy)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["not_a_regular_file"]

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def not_a_regular_file(path: str | os.PathLike[str]) -> str | None:
    """``None`` if ``path`` is a regular file (or a link to one), else what it is instead:
    ``"no such file"``, ``"a directory, not a file"``, ``"a FIFO (named pipe), not a file"``…

    Never opens the path, so a FIFO or a device cannot block or be consumed.
    """
    try:
        mode = Path(path).stat().st_mode
    except FileNotFoundError:
        return "no such file"
    except NotADirectoryError:
        return "no such file (a parent of it is a file, not a folder)"
    except OSError as exc:
        return f"cannot be examined ({exc.strerror or exc})"
    if stat.S_ISREG(mode):
        return None
    for test, kind in _KINDS:
        if test(mode):
            return f"{kind}, not a file"
    return "not a regular file"
