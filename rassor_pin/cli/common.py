"""Options, checks and output helpers shared by the subcommands.

* argparse types refusing non-finite, out-of-range and absurd numbers (:func:`number`,
  :func:`gravity`); :func:`check_memory`: a run that cannot fit in memory refused up front;
* :func:`input_file`: a path that must name a regular file (a folder, FIFO or device is named
  as such); :func:`urdf_argument`: a bare shipped URDF name resolves to the shipped file;
* :class:`OutputDir`, :func:`check_output_file`, :func:`write_file_atomically`: ``--out``
  checked before any work, existing outputs refused without ``--force``, inputs never written,
  every file staged under a temporary name in the same folder and renamed when the run
  succeeded (summary last); an OS error on writing becomes one line naming the file and the
  cause (:func:`rassor_pin.io.jsonio.write_error`);
* :func:`signals_interrupt`: SIGTERM and SIGHUP raise :class:`Interrupted` (a
  KeyboardInterrupt, as SIGINT does), so that the staging cleanup runs on every signal that
  ends a command; the final renames hold the signals until they are done;
* :func:`print_json`: one JSON object, floats at 15 significant digits.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from .._files import not_a_regular_file
from ..exceptions import OutputExistsError, RassorError
from ..io.jsonio import jsonable, write_error
from ..model.loading import MAX_GRAVITY, MIN_GRAVITY

__all__ = ["GRAVITY_RANGE_M_S2", "JSON_DIGITS", "MEMORY_PER_SAMPLE_BYTES", "CliError",
           "Interrupted", "OutputDir", "add_force_option", "add_robot_options", "broken_pipe",
           "check_memory", "check_output_file", "gravity", "input_file", "number", "print_json",
           "signals_interrupt", "urdf_argument", "write_file_atomically"]  # fmt: skip

GRAVITY_RANGE_M_S2 = (MIN_GRAVITY, MAX_GRAVITY)
"""Plausible magnitudes of gravity [m/s²] (the model's range)."""
JSON_DIGITS = 15
"""Significant digits of the floats printed as JSON (a float64 holds 15 exactly)."""
MEMORY_PER_SAMPLE_BYTES = 1024
"""Upper estimate of the memory one control period of a simulation takes [bytes]: the result's
arrays (≈ 240 B per sample, measured), the simulator's buffers, the rebuilt stack and the
files' rows."""
ENDING_SIGNALS = tuple(
    getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)
)
"""The signals that end a command (each one cleans up before it exits)."""


class CliError(RassorError, ValueError):
    """A command-line argument that cannot be used (the message names the option)."""


class Interrupted(KeyboardInterrupt):
    """A signal that ends the command, raised where the program is (``signum``: which)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def signals_interrupt() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`Interrupted` inside the block (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    old = {s: signal.signal(s, interrupt) for s in ENDING_SIGNALS if s != signal.SIGINT}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """The ending signals wait until the block is done (renames and cleanup are not cut)."""
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, ENDING_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


# --- numbers ---------------------------------------------------------------------------------


def number(
    what: str, *, low: float | None = None, high: float | None = None, low_inclusive: bool = False
) -> Callable[[str], float]:
    """An argparse ``type``: a finite float within (low, high] (``low_inclusive``: [low, high]);
    ``what`` describes it in the message, e.g. ``"a time [s]"``."""
    if low == 0.0 and not low_inclusive and high is None:
        need = "must be a positive finite number"
    else:
        bounds = [f"{'>=' if low_inclusive else '>'} {low:g}"] if low is not None else []
        bounds += [f"<= {high:g}"] if high is not None else []
        need = " ".join(["must be a finite number", " and ".join(bounds)]).rstrip()

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number ({what})") from None
        too_low = low is not None and (value < low or (value == low and not low_inclusive))
        if not math.isfinite(value) or too_low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text} {need} ({what})")
        return value

    parse.__name__ = what  # argparse names the type by it in some messages
    return parse


def gravity(text: str) -> float:
    """``--gravity``: a number; its range is checked by the model (and a scenario's
    ``robot.gravity``), so that every command says the same thing."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number (gravity [m/s²])") from None


def check_memory(duration: float, rate: float, flag: str = "--duration") -> None:
    """Refuse a run whose samples cannot fit in this machine's memory, with the estimate."""
    samples = duration * rate + 1
    need = samples * MEMORY_PER_SAMPLE_BYTES
    try:
        have = float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return
    if need > have:
        raise CliError(f"{flag} {duration:g} s at {rate:g} Hz is {samples:.3g} control periods, "
                       f"about {_bytes(need)} of memory; this machine has {_bytes(have)}: give a "
                       "shorter duration or a lower rate")  # fmt: skip


def _bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024:
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"


# --- input files and robot options -----------------------------------------------------------


def input_file(path: str | Path, flag: str) -> Path:
    """``path`` if it names a regular file, else a :class:`CliError` saying what it is."""
    problem = not_a_regular_file(path)
    if problem is not None:
        raise CliError(f"{flag} {path}: {problem}")
    return Path(path)


def urdf_argument(value: str | None) -> str | None:
    """The URDF ``--urdf VALUE`` names, absolute: a shipped URDF for a bare name not found in
    the working folder, else the path itself (the loader names a missing file, a FIFO…)."""
    if value is None:
        return None
    from ..model.files import resolve_urdf

    return str(resolve_urdf(value))


def _urdf_type(text: str) -> str:
    """argparse ``type`` of ``--urdf`` (:func:`urdf_argument`)."""
    return urdf_argument(text) or text


def add_robot_options(parser: argparse.ArgumentParser) -> None:
    """``--urdf FILE``, ``--gravity G``, ``--q-offset Q…`` and ``--payload-link NAME…``."""
    arg = parser.add_argument
    arg("--urdf", metavar="FILE", type=_urdf_type,
        help="the robot's URDF (default: the shipped urdf/rassor.urdf; a bare name such as "
        "rassor_full.urdf not found here is a shipped URDF)")  # fmt: skip
    arg("--gravity", metavar="G", type=gravity, default=None,
        help="magnitude of gravity along −z [m/s²] (default: lunar 1.65)")  # fmt: skip
    arg("--q-offset", metavar="Q", type=number("a joint offset [rad or m]"), nargs="+",
        help="q = q_urdf + offset, one per joint, for URDFs with other zero angles "
        "(default 0)")  # fmt: skip
    arg("--payload-link", metavar="NAME", action="append",
        help="a payload link whose mass is estimated (repeatable; default: the URDF's links "
        "named regolith/payload or ending in _regolith/_payload)")  # fmt: skip


def add_force_option(parser: argparse.ArgumentParser) -> None:
    """``--force``: replace outputs that exist already."""
    parser.add_argument("--force", action="store_true", help="replace existing outputs")


# --- outputs ---------------------------------------------------------------------------------


def _same(a: Path, b: Path) -> bool:
    with contextlib.suppress(OSError):
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def _check_not_input(path: Path, inputs: Iterable[str | Path | None], flag: str) -> None:
    for given in inputs:
        if given is not None and _same(path, Path(given)):
            raise CliError(
                f"{flag}: writing {path} would overwrite the input {given}; inputs are never "
                "written: choose another output"
            )


def _kind(path: Path) -> str:
    """What a path is: "a file", "a FIFO (named pipe)", …"""
    problem = not_a_regular_file(path)
    return "a file" if problem is None else problem.removesuffix(", not a file")


def _check_folder(folder: Path, flag: str, shown: str | Path) -> None:
    """Every existing ancestor of ``folder`` (and itself) is a folder, and the nearest one is
    writable."""
    existing = next(
        (p for p in (folder, *folder.parents) if p.exists() or p.is_symlink()), Path("/")
    )
    if not existing.is_dir():
        what = "is" if existing == folder else f"is under {existing}, which is"
        raise CliError(f"{flag} {shown} {what} {_kind(existing)}, not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".rassor-pin-probe-", dir=existing))
    except OSError as exc:
        raise CliError(
            f"{flag} {shown}: cannot write in {existing} ({exc.strerror or exc})"
        ) from None


def check_output_file(
    path: str | Path | None,
    flag: str,
    *,
    inputs: Sequence[str | Path | None] = (),
    force: bool = False,
) -> Path | None:
    """Check an output file before any work: not an input, not a folder, under a writable
    folder, and absent unless ``force``."""
    if path is None:
        return None
    p = Path(path)
    _check_not_input(p, inputs, flag)
    if p.is_dir():
        raise CliError(f"{flag} {path} is a folder: give a file name")
    _check_folder(p.parent, flag, path)
    if p.exists() or p.is_symlink():
        if not_a_regular_file(p) is not None:
            raise CliError(f"{flag} {path}: {not_a_regular_file(p)}")
        if not force:
            raise OutputExistsError("exists already; choose another name, or pass --force", p)
    return p


def write_file_atomically(path: Path, write: Callable[[Path], Any]) -> None:
    """Call ``write(tmp)`` on a temporary name in ``path``'s folder (same suffix), then rename
    it onto ``path``; nothing is left behind if ``write`` fails or is interrupted.

    Raises:
        RassorError: an OS error on writing (naming ``path`` and the cause).
    """
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
        os.close(fd)
        write(Path(tmp))
        with _signals_held():
            os.replace(tmp, path)
    except OSError as exc:
        raise write_error(path, exc) from None
    finally:
        if tmp is not None:
            with _signals_held(), contextlib.suppress(OSError):
                os.unlink(tmp)


class OutputDir:
    """An output folder checked before any work, written all at once at the end.

    The outputs are written into a hidden staging folder inside ``DIR`` (:meth:`path` gives
    their names there); :meth:`commit` renames them into ``DIR``, the ``last`` one (the
    summary that says the run finished) after all others, and removes the old ``last`` first
    so that it never describes a mixture. On an error or a signal before :meth:`commit` (use it
    as a context manager), nothing in ``DIR`` changes.

    Raises:
        CliError: ``DIR`` is a file (or under one), an input, or not writable.
        OutputExistsError: one of ``names`` exists in ``DIR`` and ``force`` is false.
    """

    def __init__(
        self,
        directory: str | Path,
        names: Sequence[str],
        *,
        last: str | None = None,
        inputs: Sequence[str | Path | None] = (),
        force: bool = False,
        flag: str = "--out",
    ) -> None:
        self.directory, self.names, self.last, self.flag = Path(directory), list(names), last, flag
        _check_not_input(self.directory, inputs, flag)
        for name in self.names:
            _check_not_input(self.directory / name, inputs, flag)
        existing = [n for n in self.names if (self.directory / n).exists()]
        for n in existing:
            if not_a_regular_file(self.directory / n) is not None:
                raise CliError(f"{flag} {directory}: {n} is {_kind(self.directory / n)}")
        if existing and not force:
            raise OutputExistsError(
                f"holds {', '.join(existing)} already; choose another {flag}, or pass --force "
                "to replace them",
                self.directory,
            )
        _check_folder(self.directory, flag, directory)
        self._staging: Path | None = None
        self._created: list[Path] = []

    def __enter__(self) -> OutputDir:
        return self

    def __exit__(self, kind: object, exc: BaseException | None, tb: object) -> None:
        """Abort; an OS error on writing becomes one line naming the output (in ``DIR``, not
        in the staging folder) and the cause."""
        staging = str(self._staging)
        self.abort()
        if isinstance(exc, OSError) and not isinstance(exc, BrokenPipeError):
            name = Path(exc.filename).name if isinstance(exc.filename, str) else ""
            raise write_error(
                self.directory / name if name in self.names else self.directory, exc
            ) from None
        if type(exc) is RassorError and staging in str(exc):  # io's write_error, staged name
            raise RassorError(str(exc).replace(staging, str(self.directory))) from None

    def path(self, name: str) -> Path:
        """Where to write output ``name`` now (inside the staging folder)."""
        return self.staging / name

    @property
    def staging(self) -> Path:
        """The staging folder (made, with ``DIR``, on first use)."""
        if self._staging is None:
            missing = [p for p in (self.directory, *self.directory.parents) if not p.exists()]
            self.directory.mkdir(parents=True, exist_ok=True)
            self._created = missing
            with _signals_held():
                self._staging = Path(tempfile.mkdtemp(prefix=".rassor-pin-", dir=self.directory))
        return self._staging

    def commit(self) -> list[Path]:
        """Rename every staged file into the folder (``last`` after the others)."""
        if self._staging is None:
            return []
        staged = sorted(p.name for p in self._staging.iterdir())
        order = [n for n in staged if n != self.last] + [n for n in staged if n == self.last]
        with _signals_held():
            if self.last in staged:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(self.directory / self.last)
            for name in order:
                os.replace(self._staging / name, self.directory / name)
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging, self._created = None, []
        return [self.directory / n for n in order]

    def abort(self) -> None:
        """Remove the staged files (and the folders made for them); idempotent."""
        with _signals_held():
            if self._staging is not None:
                shutil.rmtree(self._staging, ignore_errors=True)
                self._staging = None
            for folder in self._created:  # deepest first
                with contextlib.suppress(OSError):
                    folder.rmdir()
            self._created = []


# --- stdout ----------------------------------------------------------------------------------


def _round_floats(v: Any) -> Any:
    if isinstance(v, float):
        return float(f"{v:.{JSON_DIGITS}g}")
    if isinstance(v, dict):
        return {k: _round_floats(x) for k, x in v.items()}
    return [_round_floats(x) for x in v] if isinstance(v, list) else v


def print_json(obj: Any) -> None:
    """Exactly one JSON object on stdout; floats as the shortest text that reads back to the
    same :data:`JSON_DIGITS` significant digits (``1.237712``, not ``1.2377120000000001``)."""
    sys.stdout.write(json.dumps(_round_floats(jsonable(obj)), indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()


def broken_pipe() -> int:
    """After a ``BrokenPipeError`` on stdout (``rassor-pin ... | head``): point stdout at
    ``/dev/null`` so that the interpreter's last flush cannot fail again; exit status 141
    (128 + SIGPIPE), as a shell pipeline reports it."""
    with contextlib.suppress(OSError, ValueError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 141
