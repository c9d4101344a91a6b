"""The daemon's HTTP API and web page (``mailbot serve --listen HOST:PORT``).

* :mod:`.app`: :func:`make_app`, the FastAPI application over the daemon's hub and database;
* :mod:`.server`: :class:`ApiServer`, uvicorn on its own thread;
* ``static/``: the page (HTML, one JS file, CSS), served as it is.
"""

from navigation._lazy import attach

_NAMES = {"make_app": "navigation.api.app", "ApiServer": "navigation.api.server"}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = attach(__name__, _NAMES)
