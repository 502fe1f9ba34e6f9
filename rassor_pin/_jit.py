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

Start-up: numba's first dispatch initialises its CPU target, which checks for BLAS by
importing ``scipy.linalg.cython_blas``; that imports all of ``scipy.linalg`` (≈ 0.3-0.6 s
here, more than the 20 s closed loop itself costs). :func:`ready` does that initialisation
with the two extension modules numba needs (``cython_blas``, ``cython_lapack``) loaded
directly, then takes them out of ``sys.modules`` again, so a later ``import scipy.linalg``
is the ordinary one. The regressor and the controller call it when built; if anything
about it fails, numba initialises as it would have.

That first compilation happens inside the first control period and would look like a stuck
progress bar, so :func:`compile_notice` shows a bar "compiling numba kernels (one-off,
cached)" while numba compiles (its ``numba:compile`` events fire only on a cache miss, so a
warm cache shows nothing and costs nothing). Compiling at install time instead would need a
build step that this pure-Python package does not have; the notice keeps installation plain.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from numba import njit
from numba.core import event
from numba.core.caching import FunctionCache

__all__ = ["compile_notice", "jit", "ready"]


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
_READY = False


def _load_blas_extensions() -> list[str]:
    """Load scipy.linalg's cython_blas and cython_lapack without scipy.linalg; their names."""
    spec = importlib.util.find_spec("scipy")
    if spec is None or not spec.submodule_search_locations:
        return []
    linalg = Path(next(iter(spec.submodule_search_locations))) / "linalg"
    added = []
    for name in ("cython_blas", "cython_lapack"):
        full = f"scipy.linalg.{name}"
        path = next(
            (
                linalg / f"{name}{s}"
                for s in importlib.machinery.EXTENSION_SUFFIXES
                if (linalg / f"{name}{s}").is_file()
            ),
            None,
        )
        if path is None or full in sys.modules:
            break
        loader = importlib.machinery.ExtensionFileLoader(full, str(path))
        module = importlib.util.module_from_spec(
            importlib.util.spec_from_file_location(full, path, loader=loader)  # type: ignore[arg-type]
        )
        loader.exec_module(module)
        sys.modules[full] = module
        added.append(full)
    return added


def ready() -> None:
    """Initialise numba's CPU target now, cheaply (see the module docstring). Idempotent."""
    global _READY
    if _READY:
        return
    _READY = True
    added: list[str] = []
    try:
        if "scipy.linalg" not in sys.modules:
            added = _load_blas_extensions()
        from numba.core.registry import cpu_target

        cpu_target.target_context.refresh()
    except Exception:  # numba then initialises itself at the first call
        pass
    finally:
        for name in added:
            sys.modules.pop(name, None)


class _CompileBar(event.Listener):  # type: ignore[misc]
    """A tqdm counter on stderr, created at the first compilation event; it also adds up the
    time spent compiling (outermost events only: compilations nest)."""

    def __init__(self, show: bool) -> None:
        self.bar: Any = None
        self.show = show
        self.seconds = 0.0
        self._depth = 0
        self._t0 = 0.0

    def on_start(self, ev: event.Event) -> None:
        if self._depth == 0:
            self._t0 = time.perf_counter()
        self._depth += 1
        if self.bar is None and self.show:
            from tqdm import tqdm

            self.bar = tqdm(desc=_DESC, unit=" kernels", file=sys.stderr, leave=False)

    def on_end(self, ev: event.Event) -> None:
        self._depth = max(0, self._depth - 1)
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._t0
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@contextmanager
def compile_notice(enabled: bool = True) -> Iterator[_CompileBar]:
    """Within the ``with`` block, show a progress bar on stderr while numba compiles (if
    ``enabled``) and count the seconds spent compiling (the yielded object's ``seconds``)."""
    listener = _CompileBar(enabled)
    try:
        with event.install_listener("numba:compile", listener):
            yield listener
    finally:
        listener.close()
