"""The numba decorator of every kernel module, and a notice while kernels compile.

Every ``_*_kernels.py`` module decorates with :data:`jit` (``njit(cache=True, nogil=True)``):
the machine code is compiled on a kernel's first call and cached on disk in the user's cache
directory (:func:`cache_dir`: ``$RASSOR_PIN_CACHE_DIR``, else platformdirs' user cache dir, e.g.
``~/.cache/rassor-pin/numba``), never inside the installed package (an installed copy left
beside an editable one would otherwise shadow it). Only the first run on a machine (or after
numba, the source or the CPU changes) pays the compilation; later processes load the cache in
milliseconds. A cache directory that cannot be written means compiling in every process.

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
    """Where the compiled kernels are cached: ``$RASSOR_PIN_CACHE_DIR`` if set, else
    ``<user cache dir>/rassor-pin/numba``."""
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
    """numba's on-disk cache under :func:`cache_dir`, keyed also on the source of every kernel
    module."""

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
    return dispatcher


def jit_inline(fn: Callable[..., Any]) -> Any:
    """``numba.njit(inline="always")`` for a few-line helper (a view into a workspace): typed
    inside each caller instead of compiled once per literal argument, which cuts compilation."""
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
