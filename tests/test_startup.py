"""Start-up: the lazy package namespace and the command line's per-command imports."""

from __future__ import annotations

import subprocess
import sys

import rassor_pin
from rassor_pin.cli import COMMAND_HELP, SUBCOMMANDS, build_parser


def _subparsers(parser):  # type: ignore[no-untyped-def]
    return next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")


def test_placeholder_help_matches_each_command():
    """--help lists every command with the one-line help its module registers."""
    full = _subparsers(build_parser())
    registered = {a.dest: a.help for a in full._choices_actions}
    assert list(registered) == list(SUBCOMMANDS)
    assert registered == COMMAND_HELP
    lazy = _subparsers(build_parser(only=""))
    assert {a.dest: a.help for a in lazy._choices_actions} == COMMAND_HELP


def test_every_public_name_resolves_and_is_listed():
    for name in rassor_pin.__all__:
        assert getattr(rassor_pin, name) is not None, name
    assert set(rassor_pin.__all__) <= set(dir(rassor_pin))


def test_unknown_name_is_an_attribute_error():
    try:
        rassor_pin.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:
        raise AssertionError("rassor_pin.no_such_name resolved")


def _modules_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", code + "\nimport sys; print('MODULES', *sys.modules)"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return set(out.split("MODULES", 1)[1].split("MODULES", 1)[0].split())


def test_help_and_theta_do_not_load_heavy_modules():
    heavy = {"numba", "scipy", "matplotlib", "meshcat", "rassor_pin.sim.simulation"}
    help_mods = _modules_after(
        "from rassor_pin.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass"
    )
    assert not heavy & help_mods, f"{heavy & help_mods=}"
    assert "pinocchio" not in help_mods
    view_mods = _modules_after(
        "from rassor_pin.cli import main\ntry:\n    main(['view', '--help'])\nexcept SystemExit:\n"
        "    pass"
    )
    assert not (heavy | {"pinocchio", "numpy"}) & view_mods, f"{view_mods=}"
    for urdf in ("rassor.urdf", "rassor_full.urdf", "excavator_3dof.urdf"):  # the last two refused
        theta_mods = _modules_after(
            f"from rassor_pin.cli import main\nmain(['theta', '--urdf', '{urdf}'])"
        )
        assert not heavy & theta_mods, f"{urdf=} {heavy & theta_mods=}"


def test_numba_start_leaves_scipy_linalg_ordinary():
    """_jit.ready() initialises numba without importing scipy.linalg, and a later
    ``import scipy.linalg`` is the usual one (its BLAS extension is an attribute again)."""
    mods = _modules_after(
        "from rassor_pin import _jit\n_jit.ready()\nimport sys\n"
        "assert 'scipy.linalg.cython_blas' not in sys.modules, 'left behind'\n"
        "print('MODULES', *sys.modules)\n"
        "import numpy as np, scipy.linalg\n"
        "assert scipy.linalg.cython_blas.__name__ == 'scipy.linalg.cython_blas'\n"
        "assert scipy.linalg.cho_factor(np.eye(2))[0][1, 1] == 1.0\n"
        "import numba\n"
        "f = numba.njit(lambda a, b: np.dot(a, b))\n"
        "assert f(np.ones((2, 2)), np.ones(2)).tolist() == [2.0, 2.0]\n"
    )
    assert "scipy.linalg" not in mods
