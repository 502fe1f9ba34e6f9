"""Options, checks and output helpers shared by the subcommands.

* argparse types that refuse non-finite, out-of-range and absurd numbers with a clean
  message (:func:`number`, :func:`gravity`);
* :func:`input_file`: a path that must name a regular file (a directory, FIFO or device is
  named as such); :func:`urdf_argument`: a bare shipped URDF name resolves to the shipped file;
* :class:`OutputDir` and :func:`check_output_file`: ``--out`` checked before any work, existing
  outputs refused without ``--force``, inputs never written, every file staged under a
  temporary name in the same folder and renamed when the run succeeded (summary last);
* :func:`print_json`: one JSON object, floats at 15 significant digits.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from .._files import not_a_regular_file
from ..exceptions import OutputExistsError, RassorError
from ..io.jsonio import jsonable
from ..model.loading import MAX_GRAVITY, MIN_GRAVITY

__all__ = [
    "GRAVITY_RANGE_M_S2",
    "JSON_DIGITS",
    "MEMORY_PER_SAMPLE_BYTES",
    "CliError",
    "OutputDir",
    "add_force_option",
    "add_robot_options",
    "broken_pipe",
    "check_memory",
    "check_output_file",
    "gravity",
    "input_file",
    "number",
    "print_json",
    "urdf_argument",
    "write_file_atomically",
]

GRAVITY_RANGE_M_S2 = (MIN_GRAVITY, MAX_GRAVITY)
"""Plausible magnitudes of gravity [m/s²] (the model's range)."""

JSON_DIGITS = 15
"""Significant digits of the floats printed as JSON (a float64 holds 15 exactly)."""

MEMORY_PER_SAMPLE_BYTES = 1024
"""Upper estimate of the memory one control period of a simulation takes [bytes]: the result's
arrays (≈ 240 B per sample, measured), the simulator's buffers, the rebuilt stack and the
files' rows."""


class CliError(RassorError, ValueError):
    """A command-line argument that cannot be used (the message names the option)."""


# --- numbers ---------------------------------------------------------------------------------


def number(
    what: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = False,
) -> Callable[[str], float]:
    """An argparse ``type``: a finite float within (low, high] (``low_inclusive``: [low, high]).

    ``what`` describes it in the message, e.g. ``"a time [s]"``.
    """
    if low == 0.0 and not low_inclusive and high is None:
        need = "must be a positive finite number"
    else:
        bounds = []
        if low is not None:
            bounds.append(f"{'>=' if low_inclusive else '>'} {low:g}")
        if high is not None:
            bounds.append(f"<= {high:g}")
        need = "must be a finite number" + (" " + " and ".join(bounds) if bounds else "")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number ({what})") from None
        too_low = low is not None and (value < low or (value == low and not low_inclusive))
        too_high = high is not None and value > high
        if not math.isfinite(value) or too_low or too_high:
            raise argparse.ArgumentTypeError(f"{text} {need} ({what})")
        return value

    parse.__name__ = what  # argparse names the type by it in some messages
    return parse


def gravity(text: str) -> float:
    """An argparse ``type`` for ``--gravity``: a number. Its range is checked where it is used
    (the model refuses a non-finite g or one outside :data:`GRAVITY_RANGE_M_S2`, and a
    scenario's ``robot.gravity`` too), so every command says the same thing."""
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
        raise CliError(
            f"{flag} {duration:g} s at {rate:g} Hz is {samples:.3g} control periods, about "
            f"{_bytes(need)} of memory; this machine has {_bytes(have)}: give a shorter "
            "duration or a lower rate"
        )


def _bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"  # pragma: no cover


# --- input files -----------------------------------------------------------------------------


def input_file(path: str | Path, flag: str) -> Path:
    """``path`` if it names a regular file, else a :class:`CliError` saying what it is."""
    problem = not_a_regular_file(path)
    if problem is not None:
        raise CliError(f"{flag} {path}: {problem}")
    return Path(path)


def urdf_argument(value: str | None) -> str | None:
    """The URDF to load for ``--urdf VALUE``, as an absolute path: a shipped URDF for a bare
    name not found in the working folder (``--urdf rassor_drum.urdf`` from any folder), else
    the path itself (the loader names a missing file, a folder, a FIFO or a device)."""
    if value is None:
        return None
    from ..model.files import resolve_urdf

    return str(resolve_urdf(value))


def _urdf_type(text: str) -> str:
    """``--urdf``: a shipped URDF's bare name resolved (any other path is left to the loader,
    which names a missing file, a folder, a FIFO or a device as such)."""
    return urdf_argument(text) or text


def add_robot_options(parser: argparse.ArgumentParser) -> None:
    """``--urdf FILE``, ``--gravity G``, ``--q-offset Q…`` and ``--payload-link NAME…``."""
    parser.add_argument(
        "--urdf",
        metavar="FILE",
        type=_urdf_type,
        help="the robot's URDF (default: the shipped urdf/rassor.urdf; a bare name such as "
        "rassor_full.urdf not found here is a shipped URDF)",
    )
    parser.add_argument(
        "--gravity",
        metavar="G",
        type=gravity,
        default=None,
        help="magnitude of gravity along −z [m/s²] (default: lunar 1.65)",
    )
    parser.add_argument(
        "--q-offset",
        metavar="Q",
        type=number("a joint offset [rad or m]"),
        nargs="+",
        default=None,
        help="q = q_urdf + offset, one per joint, for URDFs with other zero angles (default 0)",
    )
    parser.add_argument(
        "--payload-link",
        metavar="NAME",
        action="append",
        default=None,
        help="a payload link whose mass is estimated (repeatable; default: the URDF's links "
        "named regolith/payload or ending in _regolith/_payload)",
    )


def add_force_option(parser: argparse.ArgumentParser) -> None:
    """``--force``: replace outputs that exist already."""
    parser.add_argument(
        "--force", action="store_true", help="replace output files that exist already"
    )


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
    """What a non-folder path is: "a file", "a FIFO (named pipe)", …"""
    problem = not_a_regular_file(path)
    return "a file" if problem is None else problem.removesuffix(", not a file")


def _check_parent_chain(folder: Path, flag: str, shown: str | Path) -> None:
    """Every existing ancestor of ``folder`` (and itself, if it exists) is a directory."""
    for p in (folder, *folder.parents):
        if p.exists() or p.is_symlink():
            if not p.is_dir():
                what = "is" if p == folder else f"is under {p}, which is"
                raise CliError(f"{flag} {shown} {what} {_kind(p)}, not a folder")
            return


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
    _check_parent_chain(p.parent if str(p.parent) else Path("."), flag, path)
    if p.exists() or p.is_symlink():
        if not_a_regular_file(p) is not None:
            raise CliError(f"{flag} {path}: {not_a_regular_file(p)}")
        if not force:
            raise OutputExistsError("exists already; choose another name, or pass --force", p)
    _check_writable(p.parent if str(p.parent) else Path("."), flag, path)
    return p


def _check_writable(folder: Path, flag: str, shown: str | Path) -> None:
    existing = next((a for a in (folder, *folder.parents) if a.exists()), Path("/"))
    try:
        probe = tempfile.mkdtemp(prefix=".rassor-pin-probe-", dir=existing)
    except OSError as exc:
        raise CliError(
            f"{flag} {shown}: cannot write in {existing} ({exc.strerror or exc})"
        ) from None
    os.rmdir(probe)


def write_file_atomically(path: Path, write: Callable[[Path], Any]) -> None:
    """Call ``write(tmp)`` on a temporary name in ``path``'s folder (same suffix), then rename
    it onto ``path``; nothing is left behind if ``write`` fails or is interrupted."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class OutputDir:
    """An output folder checked before any work, written all at once at the end.

    The outputs are written into a hidden staging folder inside ``DIR``
    (:meth:`path` gives their names there); :meth:`commit` renames them into ``DIR``, the
    ``last`` one (the summary that says the run finished) after all others, and removes the
    old ``last`` first so that it never describes a mixture. On an error or Ctrl-C before
    :meth:`commit` (use it as a context manager), nothing in ``DIR`` changes.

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
        self.directory = Path(directory)
        self.names = list(names)
        self.last = last
        self.flag = flag
        _check_not_input(self.directory, inputs, flag)
        _check_parent_chain(self.directory, flag, directory)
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
        _check_writable(self.directory, flag, directory)
        self._staging: Path | None = None
        self._created: list[Path] = []

    def __enter__(self) -> OutputDir:
        return self

    def __exit__(self, *exc: object) -> None:
        self.abort()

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
            self._staging = Path(tempfile.mkdtemp(prefix=".rassor-pin-", dir=self.directory))
        return self._staging

    def commit(self) -> list[Path]:
        """Rename every staged file into the folder (``last`` after the others)."""
        if self._staging is None:
            return []
        staged = sorted(p.name for p in self._staging.iterdir())
        order = [n for n in staged if n != self.last] + [n for n in staged if n == self.last]
        if self.last in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.directory / self.last)
        done = []
        for name in order:
            os.replace(self._staging / name, self.directory / name)
            done.append(self.directory / name)
        shutil.rmtree(self._staging, ignore_errors=True)
        self._staging = None
        self._created = []
        return done

    def abort(self) -> None:
        """Remove the staged files (and the folders made for them); idempotent."""
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None
        for folder in self._created:  # deepest first
            with contextlib.suppress(OSError):
                folder.rmdir()
        self._created = []


# --- stdout ----------------------------------------------------------------------------------


def _round_floats(value: Any) -> Any:
    if isinstance(value, float):
        return float(f"{value:.{JSON_DIGITS}g}")
    if isinstance(value, dict):
        return {k: _round_floats(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_round_floats(v) for v in value]
    return value


def print_json(obj: Any) -> None:
    """Exactly one JSON object on stdout; floats as the shortest text that reads back to the
    same :data:`JSON_DIGITS` significant digits (``1.237712``, not ``1.2377120000000001``)."""
    text = json.dumps(_round_floats(jsonable(obj)), indent=2, allow_nan=False)
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


def broken_pipe() -> int:
    """After a ``BrokenPipeError`` on stdout (``rassor-pin ... | head``): point stdout at
    ``/dev/null`` so that the interpreter's last flush cannot fail again; exit status 141
    (128 + SIGPIPE), as a shell pipeline reports it."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return 141
