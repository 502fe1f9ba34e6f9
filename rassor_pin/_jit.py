"""The numba decorator of every kernel module, and a notice while kernels compile.

:data:`jit` is ``njit(nogil=True)`` with numba's on-disk cache in :func:`cache_dir`
(``$RASSOR_PIN_CACHE_DIR``, else platformdirs' user cache dir), never inside the installed
package (an installed copy beside an editable one would shadow it). numba keys a cached kernel
on its own bytecode only, not on the kernels it calls, so the key also holds a hash of every
``_*_kernels.py`` module and this file: editing one recompiles all once. A cache directory that
cannot be written means compiling in every process.

:func:`ready` initialises numba's CPU target with only the two extension modules it needs from
scipy.linalg (``cython_blas``, ``cython_lapack``), not all of scipy.linalg (≈ 0.3-0.6 s).

:func:`compile_notice` shows a bar "compiling numba kernels (one-off, cached) n/total [ETA]"
while numba compiles (its ``numba:compile`` events fire only on a cache miss). When a kernel
starts compiling, the total grows by the uncached package kernels it calls (read from their
bytecode), so n/total and tqdm's ETA (the measured time per kernel) cover the phase under way.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from numba import njit
from numba.core import event
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    _CacheLocator,
    _SourceFileBackedLocatorMixin,
)

__all__ = ["cache_dir", "compile_notice", "jit", "jit_inline", "ready"]

CACHE_DIR_ENV = "RASSOR_PIN_CACHE_DIR"
"""Environment variable that overrides :func:`cache_dir`."""


def cache_dir() -> Path:
    """``$RASSOR_PIN_CACHE_DIR`` if set, else ``<user cache dir>/rassor-pin/numba``."""
    env = os.environ.get(CACHE_DIR_ENV)
    if env:
        return Path(env).expanduser()
    from platformdirs import user_cache_dir

    return Path(user_cache_dir("rassor-pin")) / "numba"


def _sources_hash() -> str:
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted([Path(__file__).resolve(), *root.rglob("_*_kernels.py")]):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


_SOURCES = _sources_hash()
_KERNELS: set[Any] = set()
"""Every dispatcher made by :func:`jit` (the kernels :func:`compile_notice` counts)."""


class _UserCacheLocator(_SourceFileBackedLocatorMixin, _CacheLocator):  # type: ignore[misc]
    """numba's cache locator for a kernel: a folder per source folder under :func:`cache_dir`."""

    def __init__(self, py_func: Any, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(cache_dir() / self.get_suitable_cache_subpath(py_file))

    def get_cache_path(self) -> str:
        return self._cache_path


class _UserCacheImpl(CompileResultCacheImpl):  # type: ignore[misc]
    _locator_classes = [_UserCacheLocator]  # noqa: RUF012 (numba's own attribute)


class _PackageCache(FunctionCache):  # type: ignore[misc]
    """numba's on-disk cache under :func:`cache_dir`, keyed also on the kernels' sources."""

    _impl_class = _UserCacheImpl

    def _index_key(self, sig: Any, codegen: Any) -> tuple[Any, ...]:
        return (*super()._index_key(sig, codegen), _SOURCES)


def jit(fn: Callable[..., Any]) -> Any:
    """``numba.njit(cache=True, nogil=True)``, with the cache key described above."""
    dispatcher = njit(nogil=True)(fn)
    try:
        dispatcher._cache = _PackageCache(dispatcher.py_func)  # type: ignore[attr-defined]
    except RuntimeError:  # no writable cache directory: compile in every process
        pass
    _KERNELS.add(dispatcher)
    return dispatcher


def jit_inline(fn: Callable[..., Any]) -> Any:
    """``numba.njit(inline="always")``: typed inside its caller (one or two), with no compile
    of its own nor one per literal argument; numba re-optimizes every called kernel inside each
    caller, so shallow call trees compile faster."""
    return njit(nogil=True, inline="always")(fn)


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
        paths = [linalg / f"{name}{s}" for s in importlib.machinery.EXTENSION_SUFFIXES]
        path = next((p for p in paths if p.is_file()), None)
        if path is None or full in sys.modules:
            break
        loader = importlib.machinery.ExtensionFileLoader(full, str(path))
        spec_ = importlib.util.spec_from_file_location(full, path, loader=loader)
        module = importlib.util.module_from_spec(spec_)  # type: ignore[arg-type]
        loader.exec_module(module)
        sys.modules[full] = module
        added.append(full)
    return added


def ready() -> None:
    """Initialise numba's CPU target now, cheaply (module doc); idempotent. If anything fails,
    numba initialises itself at the first call."""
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
    except Exception:  # numba then initialises itself
        pass
    finally:
        for name in added:
            sys.modules.pop(name, None)


def _callees(dispatcher: Any) -> set[Any]:
    """The package kernels ``dispatcher`` calls, directly or through inlined helpers."""
    found: set[Any] = set()
    todo = [dispatcher]
    while todo:
        fn = todo.pop().py_func
        for name in fn.__code__.co_names:
            d = fn.__globals__.get(name)
            if hasattr(d, "py_func") and d not in found and d is not dispatcher:
                found.add(d)
                todo.append(d)
    return found & _KERNELS


def _uncached(dispatcher: Any) -> bool:
    cache = getattr(dispatcher, "_cache", None)
    path = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return not dispatcher.overloads and not (path and os.path.exists(path))


class _CompileBar(event.Listener):  # type: ignore[misc]
    """The bar on stderr, created at the first compilation; it also adds up the time spent
    compiling (outermost events only: compilations nest)."""

    def __init__(self, show: bool) -> None:
        self.bar: Any = None
        self.show = show
        self.seconds = 0.0
        self._depth = 0
        self._t0 = 0.0
        self._counted: set[Any] = set()
        self._done: set[Any] = set()

    def on_start(self, ev: event.Event) -> None:
        if self._depth == 0:
            self._t0 = time.perf_counter()
        self._depth += 1
        d = ev.data.get("dispatcher")
        if d not in _KERNELS or d in self._counted:
            return
        new = {d} | {c for c in _callees(d) if _uncached(c)} - self._counted
        self._counted |= new
        if self.bar is None and self.show:
            from tqdm import tqdm

            self.bar = tqdm(desc=_DESC, unit=" kernels", file=sys.stderr, leave=False, total=0)
        if self.bar is not None:
            self.bar.total = max(len(self._counted), self.bar.n)
            self.bar.refresh()

    def on_end(self, ev: event.Event) -> None:
        self._depth = max(0, self._depth - 1)
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._t0
        d = ev.data.get("dispatcher")
        if d in self._counted and d not in self._done:
            self._done.add(d)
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
