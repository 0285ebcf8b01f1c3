"""Rerun's web viewer and gRPC server, as the ``rerun`` executable of the rerun-sdk wheel.

The SDK's own ``serve_web_viewer`` listens on every interface and takes no address; the executable
takes ``--bind`` for both of its ports, so the view listens on 127.0.0.1 unless the user asks for
more. The web viewer is served from the wheel (no internet needed); the page at :func:`viewer_url`
connects to the gRPC server, which the recording streams into and which keeps the recording (up to
``memory_limit``) for a browser that opens the page later.

Ports: the web page on ``port``, the gRPC server on ``port + 1``.
"""
from __future__ import annotations

import ctypes
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path
from urllib.parse import quote

START_TIMEOUT_S = 20.0


def rerun_executable() -> Path:
    import rerun_cli

    path = Path(rerun_cli.__file__).parent / "rerun"
    if not path.is_file():
        raise FileNotFoundError(f"the rerun executable of rerun-sdk is missing: {path} (pip install rerun-sdk)")
    return path


def grpc_url(host: str, port: int) -> str:
    """The URL a recording streams to (``rr.GrpcSink``)."""
    return f"rerun+http://{_client_host(host)}:{port + 1}/proxy"


def viewer_url(host: str, port: int) -> str:
    """The page to open in a browser: the web viewer, told which gRPC server to read."""
    return f"http://{_client_host(host)}:{port}/?url={quote(grpc_url(host, port), safe='')}"


def _client_host(host: str) -> str:
    """Where a client on this machine reaches a server bound to ``host`` (any interface: 127.0.0.1)."""
    return "127.0.0.1" if host in ("0.0.0.0", "::", "") else host


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the process that started the server dies."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class ViewerServer:
    """The running ``rerun --serve-web`` process; ``close()`` stops it."""

    def __init__(self, host: str = "127.0.0.1", port: int = 9090, memory_limit: str = "1GiB",
                 log_path: Path | None = None):
        if not 1 <= port < 65535:
            raise ValueError(f"view port must be 1..65534 (the gRPC server takes port + 1), not {port}")
        self.host, self.port = host, port
        for p in (port, port + 1):
            if _listening(_client_host(host), p):
                raise ValueError(f"port {p} on {host} is taken (another viewer?); choose another with --port")
        command = [str(rerun_executable()), "--serve-web", "--bind", host, "--port", str(port + 1),
                   "--web-viewer-port", str(port), "--server-memory-limit", memory_limit, "--expect-data-soon"]
        log = open(log_path, "ab") if log_path is not None else subprocess.DEVNULL
        self.process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                        preexec_fn=_die_with_parent)
        if log is not subprocess.DEVNULL:
            log.close()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not (_listening(_client_host(host), port) and _listening(_client_host(host), port + 1)):
            if self.process.poll() is not None:
                raise RuntimeError(f"the rerun server exited with code {self.process.returncode} "
                                   f"({' '.join(command)})" + (f"; see {log_path}" if log_path else ""))
            if time.monotonic() > deadline:
                self.close()
                raise RuntimeError(f"the rerun server did not listen on {host}:{port} and :{port + 1} "
                                   f"within {START_TIMEOUT_S:.0f} s")
            time.sleep(0.1)

    @property
    def url(self) -> str:
        return viewer_url(self.host, self.port)

    @property
    def grpc_url(self) -> str:
        return grpc_url(self.host, self.port)

    def close(self) -> None:
        """Stop the server: it holds nothing that is not in the recording's sinks, so it need not
        linger (a node stopping has 5 s before the launcher escalates)."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=1.5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def announce_when_serving(host: str, port: int, timeout_s: float) -> threading.Thread:
    """Print ``view: open <url>`` once the page and the gRPC server accept connections, from a daemon
    thread, so the launcher goes on starting the graph meanwhile. Printed any earlier, a browser
    opened at once got "connection refused" and stayed on that page."""
    def wait() -> None:
        deadline = time.monotonic() + timeout_s
        while not (_listening(_client_host(host), port) and _listening(_client_host(host), port + 1)):
            if time.monotonic() > deadline:
                print(f"view: nothing listens on {host}:{port} after {timeout_s:.0f} s; see the viewer's log",
                      flush=True)
                return
            time.sleep(0.1)
        print(f"view: open {viewer_url(host, port)}", flush=True)

    thread = threading.Thread(target=wait, name="view-url", daemon=True)
    thread.start()
    return thread


def _listening(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.settimeout(0.2)
        return s.connect_ex((host, port)) == 0
