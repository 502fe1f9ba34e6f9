"""Progress of the slow exports (figures, HTML): a tqdm bar with a total, or a callback.

``progress`` arguments take ``True`` (a bar on stderr), ``False`` (none), ``None`` (a bar when
stderr is a terminal) or a function called with (steps done, total steps).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from typing import TypeAlias

__all__ = ["Progress", "steps"]

Progress: TypeAlias = bool | Callable[[int, int], None] | None
"""What a ``progress`` argument takes (module doc)."""


@contextlib.contextmanager
def steps(progress: Progress, total: int, desc: str) -> Iterator[Callable[[int], None]]:
    """A ``step(k)`` function that advances the progress by k of ``total`` steps."""
    if progress is None:
        progress = bool(getattr(sys.stderr, "isatty", lambda: False)())
    if progress is True:
        from tqdm import tqdm

        bar = tqdm(
            total=total, unit="step", desc=desc, file=sys.stderr, leave=False, mininterval=0.5
        )
        try:
            yield bar.update
        finally:
            bar.close()
        return
    done = [0]

    def step(k: int) -> None:
        done[0] += k
        if callable(progress):
            progress(done[0], total)

    yield step
