"""Pure ASGI middleware: request ids, security headers, access log, 500s, body limits.

:class:`RequestContext` is the outermost layer of the app. It gives every
request an id (the client's ``X-Request-ID`` if it is a short token, else a new
one), returns it in the ``X-Request-ID`` header of every response, puts it in
every log record of the request (:class:`RequestIdFilter`), adds the security
headers, logs one access line, and turns an exception that escaped the app
into a 500 in the error shape with ``Connection: close``, so a keep-alive
client is told the connection ends instead of finding it reset.

:class:`BodyLimit` refuses bodies over ``max_body_bytes`` (413, before reading
when ``Content-Length`` says so) and bodies that do not arrive within
``body_timeout_s`` (408); both close the connection.
"""

from __future__ import annotations

import contextvars
import logging
import re
import time
import uuid

import anyio
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.errors import error_response

request_id: contextvars.ContextVar[str] = contextvars.ContextVar("request_id", default="-")
access_log = logging.getLogger("service.access")
log = logging.getLogger("service")

_TOKEN = re.compile(r"[A-Za-z0-9._:-]{1,64}")

# The API answers JSON only: nothing may be framed, sniffed or load anything. The HTML pages
# (the docs and the plan viewer) load their scripts, styles, the spec and plans from this
# origin only (no inline script).
API_CSP = "default-src 'none'; frame-ancestors 'none'"
DOCS_CSP = ("default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
            "img-src 'self' data:; connect-src 'self'; font-src 'self'; worker-src 'self' blob:; "
            "frame-ancestors 'none'; base-uri 'none'; form-action 'none'")
SECURITY_HEADERS = [
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-opener-policy", b"same-origin"),
    (b"cross-origin-resource-policy", b"same-origin"),
    (b"permissions-policy", b"camera=(), microphone=(), geolocation=()"),
    (b"cache-control", b"no-store"),
]


class RequestIdFilter(logging.Filter):
    """Adds ``record.request_id`` (``-`` outside a request) to every log record."""

    def filter(self, record: logging.LogRecord) -> bool:
        """Set ``record.request_id``; keep the record."""
        record.request_id = request_id.get()
        return True


class RequestContext:
    """Request id, security headers, access log and last-resort 500 (see the module)."""

    def __init__(self, app: ASGIApp):
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Serve one request with an id, headers, a log line and a last-resort 500."""
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        rid = ""
        for name, value in scope.get("headers", ()):
            if name == b"x-request-id":
                rid = value.decode("latin-1")
        if not _TOKEN.fullmatch(rid):
            rid = uuid.uuid4().hex
        token = request_id.set(rid)
        path = scope.get("path", "")
        page = path in ("/docs", "/redoc", "/viewer") or path.startswith("/viewer/")
        csp = DOCS_CSP if page else API_CSP
        started, status, t0 = False, 0, time.perf_counter()

        async def send_with_headers(message: Message) -> None:
            nonlocal started, status
            if message["type"] == "http.response.start":
                started, status = True, message["status"]
                headers = [(k, v) for k, v in message.get("headers", [])
                           if k not in (b"x-request-id",)]
                headers += [(b"x-request-id", rid.encode()),
                            (b"content-security-policy", csp.encode()), *SECURITY_HEADERS]
                message = {**message, "headers": headers}
            await send(message)

        try:
            await self.app(scope, receive, send_with_headers)
        except Exception:
            log.exception("internal error on %s %s", scope.get("method"), path)
            if started:  # nothing else can be said: the connection must end
                raise
            status = 500
            response = error_response(500, "internal_error",
                                      "internal error; please report this request "
                                      f"(X-Request-ID {rid})")
            await response(scope, receive, send_with_headers)
        finally:
            access_log.info('%s %s %s %.1f ms', scope.get("method"), path, status,
                            (time.perf_counter() - t0) * 1e3)
            request_id.reset(token)


class BodyLimit:
    """413 over ``max_body_bytes``, 408 if the body is not in within ``timeout_s``."""

    def __init__(self, app: ASGIApp, max_body_bytes: int, timeout_s: float):
        self.app = app
        self.max_body_bytes = max_body_bytes
        self.timeout_s = timeout_s

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Read the body within the limits, then pass it on to the app."""
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "OPTIONS"):
            return await self.app(scope, receive, send)
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = 0
                if declared > self.max_body_bytes:
                    return await self._too_large(scope, send)
        chunks, size, more = [], 0, True
        with anyio.move_on_after(self.timeout_s) as scope_timer:
            while more:
                message = await receive()
                if message["type"] != "http.request":  # client went away
                    return
                chunk = message.get("body", b"")
                size += len(chunk)
                if size > self.max_body_bytes:
                    return await self._too_large(scope, send)
                chunks.append(chunk)
                more = message.get("more_body", False)
        if scope_timer.cancelled_caught:
            response = error_response(
                408, "request_timeout",
                f"the request body did not arrive within {self.timeout_s:g} s "
                "(ROLLING_CONTACTS_BODY_TIMEOUT_S)", headers={"Connection": "close"})
            return await response(scope, _no_receive, send)
        body, replayed = b"".join(chunks), False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _too_large(self, scope: Scope, send: Send) -> None:
        response = error_response(
            413, "body_too_large",
            f"request body is over the limit of {self.max_body_bytes} bytes "
            "(ROLLING_CONTACTS_MAX_BODY_BYTES)",
            headers={"Connection": "close"},
        )
        await response(scope, _no_receive, send)


async def _no_receive() -> Message:  # pragma: no cover - error responses do not read
    return {"type": "http.disconnect"}
