"""uvicorn's httptools protocol with a header read timeout and a header size limit.

uvicorn bounds idle keep-alive connections (``timeout_keep_alive``) but not a
client that opens a connection and sends its request line and headers slowly,
or endlessly: such a connection would stay open for ever. This protocol starts
a timer when a connection is made and when a request begins; if the request
line and headers are not complete within ``header_timeout_s`` it answers 408
and closes. Request line and headers larger than ``max_header_bytes`` get 431
and the connection is closed. Both answers are in the service's error shape
(:func:`service.errors.error_document`: codes ``request_timeout`` and
``headers_too_large``) with the API's security headers; no request id, since
no request was read. The body has its own timeout
(:class:`service.middleware.BodyLimit`).

Settings come from :func:`service.settings.env_settings` (the environment, as
in uvicorn's worker processes), or from :func:`protocol_for`.
"""

from __future__ import annotations

import asyncio
import json
from typing import Any

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

from service.errors import error_document
from service.middleware import API_CSP, SECURITY_HEADERS
from service.settings import Settings, env_settings


def error_reply(status: int, reason: str, code: str, message: str) -> bytes:
    """Build a whole HTTP/1.1 error answer in the service's error shape; it closes the connection."""
    body = json.dumps(error_document(code, message, details=[
        {"field": None, "type": code, "message": message}])).encode()
    head = [f"HTTP/1.1 {status} {reason}", "content-type: application/json",
            f"content-length: {len(body)}", "connection: close",
            f"content-security-policy: {API_CSP}",
            *(f"{k.decode()}: {v.decode()}" for k, v in SECURITY_HEADERS)]
    return ("\r\n".join(head) + "\r\n\r\n").encode() + body


class GuardedHttpToolsProtocol(HttpToolsProtocol):
    """:class:`HttpToolsProtocol` plus the header timeout and size limit (see the module)."""

    settings: Settings | None = None

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        s = self.settings or env_settings()
        self._header_timeout = s.header_timeout_s
        self._max_header = s.max_header_bytes
        self._header_timer: asyncio.TimerHandle | None = None
        self._head_bytes = 0
        self._too_large = False

    def _arm(self) -> None:
        self._disarm()
        self._head_bytes = 0
        self._header_timer = self.loop.call_later(self._header_timeout, self._header_timed_out)

    def _disarm(self) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
            self._header_timer = None

    def _header_timed_out(self) -> None:
        self._header_timer = None
        if not self.transport.is_closing():
            self.transport.write(error_reply(
                408, "Request Timeout", "request_timeout",
                f"request line and headers not received within {self._header_timeout:g} s "
                "(ROLLING_CONTACTS_HEADER_TIMEOUT_S)"))
            self.transport.close()

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        """Start the header timer of the first request."""
        super().connection_made(transport)
        self._arm()

    def connection_lost(self, exc: Exception | None) -> None:
        """Stop the timer."""
        self._disarm()
        super().connection_lost(exc)

    def on_message_begin(self) -> None:
        """Start the header deadline of a new request on this connection."""
        super().on_message_begin()
        if self._header_timer is None:
            self._arm()

    def on_url(self, url: bytes) -> None:
        """Count the request line against the size limit."""
        self._count(len(url))
        super().on_url(url)

    def on_header(self, name: bytes, value: bytes) -> None:
        """Count each header against the size limit."""
        self._count(len(name) + len(value) + 4)
        super().on_header(name, value)

    def _count(self, n: int) -> None:
        self._head_bytes += n
        if self._head_bytes > self._max_header:
            self._too_large = True
            raise ValueError("request head too large")  # stops the parser

    def on_headers_complete(self) -> None:
        """Headers in: stop the header timer."""
        self._disarm()
        super().on_headers_complete()

    def send_400_response(self, msg: str) -> None:
        """Answer a parse error: 431 if it was the size limit, else uvicorn's 400."""
        if self._too_large:
            self._disarm()
            self.transport.write(error_reply(
                431, "Request Header Fields Too Large", "headers_too_large",
                f"request line and headers over the limit of {self._max_header} bytes "
                "(ROLLING_CONTACTS_MAX_HEADER_BYTES)"))
            self.transport.close()
            return
        super().send_400_response(msg)


def protocol_for(settings: Settings) -> type[GuardedHttpToolsProtocol]:
    """Make the protocol class with ``settings`` (for a server started in this process)."""
    return type("GuardedHttpToolsProtocol", (GuardedHttpToolsProtocol,), {"settings": settings})


def uvicorn_options(settings: Settings, log_level: str = "info") -> dict[str, Any]:
    """Uvicorn options for the connection layer from ``settings``."""
    return {
        "http": protocol_for(settings) if settings is not env_settings() else
        GuardedHttpToolsProtocol,
        "timeout_keep_alive": settings.keep_alive_s,
        "limit_concurrency": settings.max_connections,
        "timeout_graceful_shutdown": settings.shutdown_timeout_s,
        "log_config": log_config(log_level),
        "log_level": log_level,
        "access_log": False,  # service.access logs each request, with its id
    }


def log_config(level: str = "info") -> dict[str, Any]:
    """Uvicorn's logging config plus the service's loggers, with the request id."""
    from uvicorn.config import LOGGING_CONFIG

    cfg: dict[str, Any] = {**LOGGING_CONFIG}
    cfg["filters"] = {"request_id": {"()": "service.middleware.RequestIdFilter"}}
    cfg["formatters"] = {**LOGGING_CONFIG["formatters"], "service": {
        "format": "%(asctime)s %(levelname)s %(name)s [%(request_id)s] %(message)s"}}
    cfg["handlers"] = {**LOGGING_CONFIG["handlers"], "service": {
        "class": "logging.StreamHandler", "formatter": "service", "filters": ["request_id"],
        "stream": "ext://sys.stderr"}}
    cfg["loggers"] = {**LOGGING_CONFIG["loggers"],
                      "service": {"handlers": ["service"], "level": level.upper(),
                                  "propagate": False}}
    return cfg
