"""The ``rassor-pin`` command.

Each subcommand lives in its own module of this package, which exposes
``register(subparsers)``; :func:`main` turns every :class:`~rassor_pin.exceptions.RassorError`
into a one-paragraph message on stderr and exit status 2 (no traceback).

Start-up cost: :func:`main` imports only the module of the command chosen on the command
line (``rassor-pin theta`` never loads numba, SciPy, matplotlib or meshcat); the others
appear in ``rassor-pin --help`` as placeholders carrying the one-line help of
:data:`COMMAND_HELP` (a test checks it equals the help each module registers).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ..exceptions import RassorError

#: Subcommands, in the order ``rassor-pin --help`` lists them (module: the name with "_").
SUBCOMMANDS = ("theta", "simulate", "estimate", "variant", "excite", "sweep", "view", "base-params")

#: The one-line help of each subcommand (what its module's ``register`` passes as ``help``).
COMMAND_HELP: dict[str, str] = {
    "theta": "print a URDF's θ = [p1, p2, p3, G1, G2, fv1, fv2, fs1, fs2] and known constants",
    "simulate": "run the ICL closed loop (the paper's §V simulation by default)",
    "estimate": "estimate the payload masses from a logged run (CSV of t, q, τ, or a ROS bag)",
    "variant": "write a URDF variant of the robot (arm length, masses, drum offset, friction)",
    "excite": "design a trajectory that identifies the regolith mass from the start",
    "sweep": "Monte Carlo over seeds and scenario fields; runs.csv + errors.png",
    "view": "replay a run saved by `simulate --out DIR` in a live meshcat viewer",
    "base-params": "print the identifiable (base) parameters of any fixed-base URDF",
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser: ``only`` that subcommand imported and registered (the others get
    a placeholder with their one-line help, enough for ``--help``), or every one for ``None``."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="rassor-pin",
        description="Adaptive control and online regolith-mass estimation for excavator arms "
        "(RASSOR), after Greene et al.'s integral concurrent learning, on Pinocchio.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMANDS:
        if only is None or name == only:
            importlib.import_module(f"{__name__}.{name.replace('-', '_')}").register(sub)
        else:
            sub.add_parser(name, help=COMMAND_HELP[name], add_help=False)
    return parser


def _chosen(argv: Sequence[str]) -> str | None:
    """The subcommand named on the command line (the first non-option word), if any."""
    word = next((w for w in argv if not w.startswith("-")), None)
    return word if word in SUBCOMMANDS else None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 bad input, 3 failed run)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(only=_chosen(argv) or "")  # no valid command: no module is needed
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a bad argument (argparse said which)
        return exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 2
    from .common import broken_pipe, signals_interrupt

    try:
        with signals_interrupt():
            status = args.func(args)
    except RassorError as exc:
        print(f"rassor-pin {args.command}: error: {exc}", file=sys.stderr)
        return 3 if isinstance(exc, RuntimeError) else 2
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP (common.Interrupted)
        print(f"rassor-pin {args.command}: interrupted ({str(exc) or 'SIGINT'})", file=sys.stderr)
        return 128 + getattr(exc, "signum", 2)
    except BrokenPipeError:  # stdout closed early (`rassor-pin ... | head`)
        return broken_pipe()
    except OSError as exc:  # an OS error no command turned into a message of its own
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"rassor-pin {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
