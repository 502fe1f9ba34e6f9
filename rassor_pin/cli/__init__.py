"""The ``rassor-pin`` command.

Each subcommand lives in its own module of this package, which exposes
``register(subparsers)``; :func:`main` turns every :class:`~rassor_pin.exceptions.RassorError`
into a one-paragraph message on stderr and exit status 2 (no traceback).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ..exceptions import RassorError

#: Subcommand modules, in the order ``rassor-pin --help`` lists them.
SUBCOMMANDS: tuple[str, ...] = (
    "theta",
    "simulate",
    "estimate",
    "variant",
    "excite",
    "sweep",
    "view",
    "base_params",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="rassor-pin",
        description="Adaptive control and online regolith-mass estimation for excavator arms "
        "(RASSOR), after Greene et al.'s integral concurrent learning, on Pinocchio.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 bad input, 3 failed run)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a bad argument (argparse said which)
        return exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 2
    try:
        status = args.func(args)
    except RassorError as exc:
        print(f"rassor-pin {args.command}: error: {exc}", file=sys.stderr)
        return 3 if isinstance(exc, RuntimeError) else 2
    except KeyboardInterrupt:
        print(f"rassor-pin {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed early (`rassor-pin ... | head`)
        from .common import broken_pipe

        return broken_pipe()
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
