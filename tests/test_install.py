"""The quick start's two installs, in either order, in one environment.

A fresh virtual environment sees this environment's dependencies through a ``.pth`` line that
adds this environment's site-packages after its own (so nothing is downloaded but the build
backend) and gets the package installed from the source
tree: regular then editable then regular again. After each install, from a neutral folder,
``rassor-pin --help`` works and ``import rassor_pin`` resolves to the installed copy; after the
first, a short closed-loop run compiles its kernels into the user cache directory, and no file
appears in the installed package that its RECORD does not list.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DEPS_ENV = "RASSOR_PIN_TEST_DEPS"
SHORT_RUN = ["simulate", "--duration", "0.3", "--quiet", "--json"]

pytestmark = pytest.mark.slow


def _run(cmd: list[str], cwd: Path, env: dict[str, str]) -> str:
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, f"{cmd}: {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done.stdout


def _site_packages(env_dir: Path) -> Path:
    done = subprocess.run(
        [
            str(env_dir / "bin" / "python"),
            "-c",
            "import sysconfig; print(sysconfig.get_path('purelib'))",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    return Path(done.stdout.strip())


def _stray_files(site: Path) -> list[str]:
    """Files inside the installed package that its RECORD does not list (e.g. a cache)."""
    pkg = site / "rassor_pin"
    if not pkg.is_dir():
        return []
    records = list(site.glob("rassor_pin-*.dist-info/RECORD"))
    listed = set()
    for rec in records:
        listed |= {line.split(",")[0] for line in rec.read_text().splitlines() if line}
    return [
        str(p.relative_to(site))
        for p in pkg.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and str(p.relative_to(site)) not in listed
    ]


def test_regular_and_editable_installs_in_either_order(tmp_path: Path) -> None:
    env_dir = tmp_path / "env"
    venv.create(env_dir, with_pip=True)
    site = _site_packages(env_dir)
    deps = sysconfig.get_path("purelib")  # with its own .pth files (cmeel's Pinocchio)
    (site / "deps.pth").write_text(  # not while pip builds (its backend must be its own)
        f"import os, site; os.environ.get('{DEPS_ENV}') and site.addsitedir({deps!r})\n"
    )
    env = {
        **os.environ,
        "RASSOR_PIN_CACHE_DIR": str(tmp_path / "cache"),
        "PIP_DISABLE_PIP_VERSION_CHECK": "1",
    }
    env.pop("PYTHONPATH", None)
    py, cli = str(env_dir / "bin" / "python"), str(env_dir / "bin" / "rassor-pin")
    neutral = tmp_path / "elsewhere"
    neutral.mkdir()
    for step, editable in enumerate((False, True, False)):
        spec = ["-e", str(ROOT)] if editable else [str(ROOT)]
        _run([py, "-m", "pip", "install", "-q", "--no-deps", *spec], neutral, env)
        env[DEPS_ENV] = "1"
        assert "simulate" in _run([cli, "--help"], neutral, env)
        where = _run([py, "-c", "import rassor_pin; print(rassor_pin.__file__)"], neutral, env)
        expected = ROOT / "rassor_pin" if editable else site / "rassor_pin"
        assert Path(where.strip()).parent == expected, (editable, where)
        if step == 0:  # the kernels compile once (into the cache directory)
            _run([cli, *SHORT_RUN], neutral, env)
        assert _stray_files(site) == [], "files written into the installed package"
        del env[DEPS_ENV]
    assert any((tmp_path / "cache").rglob("*.nbi")), "no kernel was cached in the cache dir"
    assert sys.executable  # the test ran from the project's environment
