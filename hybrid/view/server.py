"""The view's HTTP server: the standard library's ThreadingHTTPServer on 127.0.0.1.

Routes (all GET): ``/`` the page and ``/static/NAME`` its script and style (files shipped in the
package, nothing fetched from elsewhere); ``/api/NAME?...`` one JSON answer of
:class:`~hybrid.view.data.Catalog` each (``listing``, ``sources``, ``task``, ``step``, ``episode``,
``check``, ``curve``, ``report``); ``/report-file?id=&name=`` a report's figure. Bad input is a
400 with the :class:`~hybrid.errors.HybridError`'s JSON (message, hint); anything else a 500 with
its message. Each request runs on its own thread; the catalog keeps what it computed.
"""

from __future__ import annotations

import errno
import json
import sys
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib.resources import files
from urllib.parse import parse_qs, urlparse

from hybrid.errors import HybridError, UsageError
from hybrid.view.data import Catalog, as_plain

HOST = "127.0.0.1"
STATIC_TYPES = {".html": "text/html", ".js": "text/javascript", ".css": "text/css", ".svg": "image/svg+xml"}
FIGURE_TYPES = {".png": "image/png", ".svg": "image/svg+xml"}


def static_file(name: str) -> bytes | None:
    """A file of the page shipped in the package (None: no such file)."""
    if "/" in name or name.startswith(".") or not any(name.endswith(s) for s in STATIC_TYPES):
        return None
    resource = files("hybrid.view").joinpath("static", name)
    return resource.read_bytes() if resource.is_file() else None


def _api(catalog: Catalog, name: str, query: dict[str, str]) -> dict:
    q = query.get
    routes = {
        "listing": lambda: catalog.listing(),
        "sources": lambda: catalog.sources(q("domain", ""), q("problem", "")),
        "task": lambda: catalog.task_summary(q("domain", ""), q("problem", ""), q("source", "optimal")),
        "step": lambda: catalog.step(
            q("domain", ""), q("problem", ""), q("source", "optimal"), q("start"), q("path")
        ),
        "episode": lambda: catalog.episode(
            q("domain", ""), q("problem", ""), q("source", "optimal"), q("start")
        ),
        "check": lambda: catalog.check(q("domain", ""), q("problem", ""), q("source", "optimal")),
        "curve": lambda: catalog.curve(q("run", "")),
        "report": lambda: catalog.report(q("id", "")),
    }
    if name not in routes:
        raise UsageError(f"no answer named {name!r}", hint=f"one of {', '.join(routes)}")
    return routes[name]()


def make_handler(catalog: Catalog, log: bool = False) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "hybrid-view"

        def log_message(self, format: str, *args) -> None:
            if log:
                sys.stderr.write(f"hybrid view: {format % args}\n")

        def _send(self, status: int, body: bytes, content_type: str) -> None:
            self.send_response(status)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, status: int, data: dict) -> None:
            self._send(status, json.dumps(as_plain(data)).encode("utf-8"), "application/json")

        def do_GET(self) -> None:
            port = self.server.server_address[1]
            if self.headers.get("Host") not in (f"{HOST}:{port}", f"localhost:{port}"):
                # a page elsewhere reaching this port through a name of its own (DNS rebinding)
                self._json(HTTPStatus.FORBIDDEN, {"message": f"this server answers {HOST}:{port} only"})
                return
            url = urlparse(self.path)
            query = {k: v[-1] for k, v in parse_qs(url.query).items()}
            try:
                if url.path in ("/", "/index.html"):
                    self._send(HTTPStatus.OK, static_file("index.html") or b"", "text/html; charset=utf-8")
                elif url.path.startswith("/static/"):
                    name = url.path[len("/static/") :]
                    body = static_file(name)
                    if body is None:
                        self._json(HTTPStatus.NOT_FOUND, {"message": f"no file {name}"})
                        return
                    suffix = name[name.rfind(".") :]
                    self._send(HTTPStatus.OK, body, f"{STATIC_TYPES[suffix]}; charset=utf-8")
                elif url.path.startswith("/api/"):
                    self._json(HTTPStatus.OK, _api(catalog, url.path[len("/api/") :], query))
                elif url.path == "/report-file":
                    path = catalog.report_file(query.get("id", ""), query.get("name", ""))
                    self._send(HTTPStatus.OK, path.read_bytes(), FIGURE_TYPES[path.suffix])
                else:
                    self._json(HTTPStatus.NOT_FOUND, {"message": f"nothing at {url.path}"})
            except HybridError as error:
                self._json(HTTPStatus.BAD_REQUEST, error.to_dict())
            except BrokenPipeError:
                pass  # the page went away before the answer
            except Exception as error:  # a bug: say it on the page, keep serving
                self._json(
                    HTTPStatus.INTERNAL_SERVER_ERROR, {"error": type(error).__name__, "message": str(error)}
                )

    return Handler


class ViewServer:
    """The page and its answers on 127.0.0.1:``port`` (0: a free port, chosen by the system)."""

    def __init__(self, catalog: Catalog, port: int = 0, log: bool = False):
        try:
            self.httpd = ThreadingHTTPServer((HOST, port), make_handler(catalog, log))
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                raise UsageError(
                    f"port {port} on {HOST} is in use",
                    hint="choose another --port, or leave it out for a free one",
                ) from None
            if error.errno == errno.EACCES:
                raise UsageError(
                    f"port {port} needs privileges", hint="choose a port above 1023, or leave --port out"
                ) from None
            raise
        self.httpd.daemon_threads = True
        self.catalog = catalog
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return self.httpd.server_address[1]

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/"

    def serve_forever(self) -> None:
        try:
            self.httpd.serve_forever(poll_interval=0.2)
        finally:
            self.httpd.server_close()

    def start(self) -> ViewServer:
        """Serve on a background thread (tests, benchmarks); :meth:`stop` ends it."""
        self._thread = threading.Thread(
            target=self.httpd.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        if self._thread is not None:
            self._thread.join()
