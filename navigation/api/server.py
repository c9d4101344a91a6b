"""The API's HTTP server: uvicorn on its own thread and event loop, in the daemon's process.

    server = ApiServer(app, "127.0.0.1", 8080).start()   # waits until it listens
    server.port                                           # the port (one the OS chose for 0)
    server.stop()                                         # bounded

Its requests run on uvicorn's loop and FastAPI's worker threads, never on the daemon's control
thread; signals stay the main thread's (uvicorn installs no handlers off the main thread).
"""

import logging
import threading
import time

import uvicorn

from navigation.errors import DaemonError

__all__ = ["ApiServer"]

log = logging.getLogger(__name__)


class ApiServer:
    """uvicorn serving ``app`` on ``host:port`` in the thread ``mailbot-http`` (HTTPS with
    ``tls``, a :class:`navigation.api.app.Tls`)."""

    def __init__(self, app, host: str, port: int, tls=None) -> None:
        config = uvicorn.Config(
            app,
            host=host,
            port=port,
            log_level="warning",
            lifespan="off",
            access_log=False,
            ssl_certfile=None if tls is None else str(tls.cert),
            ssl_keyfile=None if tls is None else str(tls.key),
        )
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._run, name="mailbot-http", daemon=True)
        self._error: BaseException | None = None
        self.host = host
        self.port = port

    def _run(self) -> None:
        try:
            self._server.run()
        except BaseException as err:  # captured: start() reports it
            self._error = err

    def start(self, timeout_s: float = 10.0) -> "ApiServer":
        """Start serving; returns once it listens.

        Raises:
            DaemonError: it could not listen (the address in use, a host not of this machine).
        """
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                why = self._error or "it stopped at once (the address may be in use)"
                raise DaemonError(
                    f"--listen {self.host}:{self.port}: the web server could not start ({why}); "
                    "give another address or port"
                )
            time.sleep(0.01)
        sockets = [s for server in self._server.servers for s in server.sockets]
        if sockets:
            self.port = sockets[0].getsockname()[1]
        return self

    def stop(self, timeout_s: float = 1.0) -> None:
        """Stop serving (idempotent; open event streams are cut)."""
        self._server.should_exit = True
        self._server.force_exit = True
        if self._thread.is_alive():
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                log.warning("the web server did not stop within %g s", timeout_s)

    def __enter__(self) -> "ApiServer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
