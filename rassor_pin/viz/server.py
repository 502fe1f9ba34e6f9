"""A meshcat zmq + web server in a child process that never outlives its Python.

Every :class:`MeshcatServer` terminates its process in :meth:`MeshcatServer.close` (also on
``with`` exit, on garbage collection and at interpreter exit). The server is also told by the
kernel to exit when the thread that started it ends (Linux ``PR_SET_PDEATHSIG``), so a killed
Python leaves no orphan either; start servers from a thread that lives as long as they do
(e.g. the main thread).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
import weakref

__all__ = ["SERVER_START_TIMEOUT", "MeshcatServer"]

SERVER_START_TIMEOUT = 20.0
"""How long the server may take to print its URLs [s]."""

_LAUNCHER = """
import ctypes, os, runpy, signal, sys
parent = int(sys.argv[1])
try:
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
except Exception:
    pass
if os.getppid() != parent:
    sys.exit(0)
sys.argv = ["meshcat-server"]
runpy.run_module("meshcat.servers.zmqserver", run_name="__main__")
"""


def _stop_process(proc: subprocess.Popen[bytes], timeout: float = 5.0) -> None:
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            proc.terminate()
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
    with contextlib.suppress(Exception):
        proc.wait(timeout=timeout)


class MeshcatServer:
    """A meshcat zmq + web server in a child process, stopped by :meth:`close`.

    The server (meshcat's ``meshcat.servers.zmqserver``) listens on 127.0.0.1 only: zmq on
    the first free port from 6000, the browser page on the first free port from 7000.

    Attributes:
        process: The server's process.
        zmq_url: Where clients send commands, e.g. ``tcp://127.0.0.1:6000``.
        web_url: The page to open in a browser, e.g. ``http://127.0.0.1:7000/static/``.

    Raises:
        RuntimeError: the server did not start within 20 s.
    """

    def __init__(self) -> None:
        import meshcat

        env = dict(os.environ)
        site = os.path.dirname(os.path.dirname(os.path.abspath(meshcat.__file__)))
        env["PYTHONPATH"] = os.pathsep.join(p for p in (site, env.get("PYTHONPATH")) if p)
        env["PYTHONWARNINGS"] = "ignore::DeprecationWarning"
        self.process: subprocess.Popen[bytes] = subprocess.Popen(
            [sys.executable, "-u", "-c", _LAUNCHER, str(os.getpid())],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,  # Ctrl-C in a terminal reaches us, not the server
        )
        self._finalizer = weakref.finalize(self, _stop_process, self.process)
        try:
            self.zmq_url, self.web_url = self._read_urls()
        except BaseException:
            self.close()
            raise
        # Keep reading the server's stdout so that it can never block on a full pipe.
        self._drain = threading.Thread(target=self._drain_stdout, daemon=True)
        self._drain.start()

    def _read_urls(self) -> tuple[str, str]:
        found: dict[str, str] = {}

        def read_lines() -> None:
            while len(found) < 2:
                line = self.process.stdout.readline()  # type: ignore[union-attr]
                if not line:
                    return
                key, _, value = line.decode("utf-8", "replace").strip().partition("=")
                if key in ("zmq_url", "web_url"):
                    found[key] = value

        reader = threading.Thread(target=read_lines, daemon=True)
        reader.start()
        reader.join(SERVER_START_TIMEOUT)
        if len(found) < 2:
            code = self.process.poll()
            why = (
                f"exit status {code}" if code is not None else f"within {SERVER_START_TIMEOUT:g} s"
            )
            raise RuntimeError(
                f"the meshcat server did not start ({why}); check that "
                "`python -m meshcat.servers.zmqserver` runs"
            )
        return found["zmq_url"], found["web_url"]

    def _drain_stdout(self) -> None:
        with contextlib.suppress(Exception):
            while self.process.stdout.readline():  # type: ignore[union-attr]
                pass

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self.process.poll() is None

    def close(self) -> None:
        """Terminate the server process and wait for it (idempotent)."""
        self._finalizer()
        if self.process.stdout is not None:
            with contextlib.suppress(Exception):
                self.process.stdout.close()

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "running" if self.running else "stopped"
        return f"<MeshcatServer pid={self.process.pid} {self.web_url} ({state})>"
