"""Serves the FastAPI app with uvicorn in a background thread of the daemon.

``ApiServer(app, host="127.0.0.1", port=8765, *, allow_remote=False)``; ``start()`` returns
once the socket listens (``port=0`` picks a free port; ``.port`` and ``.url`` tell which);
``stop()`` shuts it down. A non-loopback ``host`` is refused unless ``allow_remote=True``,
and is then logged as a warning: the API serves health data.
"""

from __future__ import annotations

import ipaddress
import logging
import socket
import threading

import anyio.to_thread
import uvicorn
from fastapi import FastAPI

from gaitwatch.api.deps import MAX_SESSIONS

logger = logging.getLogger(__name__)

# Request threads: as many as read sessions may be open (`gaitwatch.api.deps`), fewer than
# the database's pooled connections. anyio's default of 40 threads against 15 connections
# gave pool time-outs at 80 clients (issue 19); on 2 cores more threads add no throughput
# (the GIL), only memory.
API_THREADS = MAX_SESSIONS


def is_loopback(host: str) -> bool:
    """Whether ``host`` is ``localhost`` or a loopback IP address (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class _Server(uvicorn.Server):
    """uvicorn's server, telling a thread when it listens."""

    def __init__(self, config: uvicorn.Config) -> None:
        super().__init__(config)
        self.ready = threading.Event()

    async def startup(self, sockets: list[socket.socket] | None = None) -> None:
        anyio.to_thread.current_default_thread_limiter().total_tokens = API_THREADS
        await super().startup(sockets=sockets)
        self.ready.set()


class ApiServer:
    """The REST API on ``host:port``, run by uvicorn in a daemon thread."""

    def __init__(
        self,
        app: FastAPI,
        host: str = "127.0.0.1",
        port: int = 8765,
        *,
        allow_remote: bool = False,
        log_level: str = "warning",
    ) -> None:
        if not 0 <= port <= 65535:
            raise ValueError(f"API port {port} is out of range 0..65535 (0 picks a free one)")
        if not is_loopback(host):
            if not allow_remote:
                raise ValueError(
                    f"refusing to serve the API on {host!r}, which is not a loopback address: "
                    "gait data would be reachable from the network. Use 127.0.0.1, or set "
                    "[api] allow_remote = true to do it on purpose"
                )
            logger.warning(
                "the API listens on %s, which is not loopback: anyone on that network with "
                "the token can read gait data",
                host,
            )
        self.app = app
        self.host = host
        self.port = port
        self.log_level = log_level
        self._server: _Server | None = None
        self._thread: threading.Thread | None = None
        self._socket: socket.socket | None = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    def _bind(self) -> socket.socket:
        family, kind, proto, _, address = socket.getaddrinfo(
            self.host, self.port, type=socket.SOCK_STREAM
        )[0]
        sock = socket.socket(family, kind, proto)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(address)
        except OSError as exc:
            sock.close()
            raise OSError(
                exc.errno,
                f"cannot listen on {self.host}:{self.port} ({exc.strerror}); is another "
                "gaitwatch running? Set [api] port to a free port, or 0 for any",
            ) from None
        sock.set_inheritable(False)
        return sock

    def start(self, timeout_s: float = 15.0) -> None:
        """Bind, start uvicorn in a thread, and return once it accepts connections."""
        if self._thread is not None:
            raise RuntimeError("ApiServer.start() called twice")
        self._socket = self._bind()
        self.port = self._socket.getsockname()[1]
        config = uvicorn.Config(
            self.app,
            log_level=self.log_level,
            log_config=None,  # leave the daemon's logging set-up alone
            access_log=False,
            lifespan="on",
            timeout_graceful_shutdown=3,
        )
        self._server = _Server(config)
        self._thread = threading.Thread(
            target=self._server.run,
            kwargs={"sockets": [self._socket]},
            name="gaitwatch-api",
            daemon=True,
        )
        self._thread.start()
        while not self._server.ready.wait(0.05):
            if not self._thread.is_alive():
                self._close_socket()
                raise RuntimeError(f"the API server on {self.url} stopped while starting")
            timeout_s -= 0.05
            if timeout_s <= 0:
                self.stop()
                raise TimeoutError(f"the API server on {self.url} did not start in time")
        logger.info("API listening on %s", self.url)

    def stop(self, timeout_s: float = 10.0) -> None:
        """Ask uvicorn to finish open requests and exit; wait for its thread."""
        if self._server is None or self._thread is None:
            return
        self._server.should_exit = True
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            self._server.force_exit = True
            self._thread.join(timeout_s)
        self._close_socket()
        self._server = None
        self._thread = None
        logger.info("API on %s stopped", self.url)

    def _close_socket(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None

    def __enter__(self) -> ApiServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
