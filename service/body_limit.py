"""Reject request bodies over ``max_body_bytes`` with 413 in the service's error shape.

A pure ASGI middleware (no per-request task, unlike ``BaseHTTPMiddleware``):
a declared ``Content-Length`` over the limit is refused before the body is
read; otherwise the body is read up to the limit and replayed to the app,
which would buffer it whole anyway to parse the JSON.
"""

from __future__ import annotations

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.errors import error_response


class BodyLimitMiddleware:
    def __init__(self, app: ASGIApp, max_body_bytes: int):
        self.app = app
        self.max_body_bytes = max_body_bytes

    async def _reject(self, scope: Scope, send: Send) -> None:
        response = error_response(
            413, "body_too_large",
            f"request body is over the limit of {self.max_body_bytes} bytes "
            "(ROLLING_CONTACTS_MAX_BODY_BYTES)",
            headers={"Connection": "close"},
        )
        await response(scope, _no_receive, send)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "OPTIONS"):
            return await self.app(scope, receive, send)
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = 0
                if declared > self.max_body_bytes:
                    return await self._reject(scope, send)
        chunks, size, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] != "http.request":  # client went away
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_body_bytes:
                return await self._reject(scope, send)
            chunks.append(chunk)
            more = message.get("more_body", False)
        body, replayed = b"".join(chunks), False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


async def _no_receive() -> Message:  # pragma: no cover - error responses do not read
    return {"type": "http.disconnect"}
