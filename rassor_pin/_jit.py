"""The numba decorator of every kernel module, and a notice while kernels compile.

Every ``_*_kernels.py`` module decorates with :data:`jit` (``njit(cache=True, nogil=True)``):
the machine code is compiled on a kernel's first call and cached on disk next to its module
(``__pycache__/*.nbi``, ``*.nbc``), so only the very first run on a machine (or after numba,
the source or the CPU changes) pays the compilation (≈ 10 s for the closed loop); later
processes load the cache in milliseconds.

numba keys a cached kernel on its own bytecode only, not on the kernels it calls from other
modules (a stale ``control_step`` would keep an old ``combine_basis`` inlined, silently). So
:data:`jit` adds to every key a hash of the source of all the package's kernel modules
(``_*_kernels.py`` and this file): editing any of them recompiles every kernel once.

That first compilation happens inside the first control period and would look like a stuck
progress bar, so :func:`compile_notice` shows a bar "compiling numba kernels (one-off,
cached)" while numba compiles (its ``numba:compile`` events fire only on a cache miss, so a
warm cache shows nothing and costs nothing). Compiling at install time instead would need a
build step that this pure-Python package does not have; the notice keeps installation plain.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from numba import njit
from numba.core import event
from numba.core.caching import FunctionCache

__all__ = ["compile_notice", "jit"]


def _sources_hash() -> str:
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted([Path(__file__).resolve(), *root.rglob("_*_kernels.py")]):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


_SOURCES = _sources_hash()


class _PackageCache(FunctionCache):  # type: ignore[misc]
    """numba's on-disk cache, keyed also on the source of every kernel module."""

    def _index_key(self, sig: Any, codegen: Any) -> tuple[Any, ...]:
        return (*super()._index_key(sig, codegen), _SOURCES)


def jit(fn: Callable[..., Any]) -> Any:
    """``numba.njit(cache=True, nogil=True)``, with the cache key described above."""
    dispatcher = njit(nogil=True)(fn)
    dispatcher._cache = _PackageCache(dispatcher.py_func)  # type: ignore[attr-defined]
    return dispatcher


_DESC = "compiling numba kernels (one-off, cached)"


class _CompileBar(event.Listener):  # type: ignore[misc]
    """A tqdm counter on stderr, created at the first compilation event."""

    def __init__(self) -> None:
        self.bar: Any = None

    def on_start(self, ev: event.Event) -> None:
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(desc=_DESC, unit=" kernels", file=sys.stderr, leave=False)

    def on_end(self, ev: event.Event) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@contextmanager
def compile_notice(enabled: bool = True) -> Iterator[None]:
    """Show a progress bar on stderr while numba compiles inside the ``with`` block."""
    if not enabled:
        yield
        return
    listener = _CompileBar()
    try:
        with event.install_listener("numba:compile", listener):
            yield
    finally:
        listener.close()
