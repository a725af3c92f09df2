"""The control surface's outer guard, a plain ASGI middleware that runs before any route.

- Host header: only names this server is reached by (`allowed_hosts`, plus loopback), so a page
  on another site cannot read /status or /events through DNS rebinding.
- Request bodies are counted as they stream in (chunked or not): past the limit the request is
  answered 413 before the rest is read, so nothing spools more than the limit to disk.
- Uploads (`POST /checkpoints`) check the bearer token *before* the body is read: without a
  valid token not one body byte reaches the multipart parser or a temp file.
- Every response carries a Content-Security-Policy (everything from 'self': scripts, styles,
  images, fetch/EventSource; WebGL needs nothing more; no inline scripts) and frame/sniffing
  headers.
"""

from __future__ import annotations

import json
from collections.abc import Awaitable, Callable, Iterable
from typing import Any

from starlette.exceptions import HTTPException

from server.api.deps import bearer_problem
from server.config import ServerSettings

Scope = dict[str, Any]
Message = dict[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
App = Callable[[Scope, Receive, Send], Awaitable[None]]

UPLOAD_PATH = "/checkpoints"
MULTIPART_SLACK = 1024 * 1024  # form boundaries and headers on top of the file itself
MAX_OTHER_BODY = 64 * 1024  # JSON bodies (goals) are a few hundred bytes
LOOPBACK_HOSTS = frozenset({"127.0.0.1", "localhost", "::1"})
# Nothing inline: the page and /docs keep every script and stylesheet in /static (scripts may still
# set element.style, which CSP allows).
CONTENT_SECURITY_POLICY = (
    "default-src 'self'; script-src 'self'; style-src 'self'; "
    "img-src 'self' data: blob:; "
    "connect-src 'self'; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
    "form-action 'self'; frame-ancestors 'none'"
)
SECURITY_HEADERS: tuple[tuple[bytes, bytes], ...] = (
    (b"content-security-policy", CONTENT_SECURITY_POLICY.encode()),
    (b"x-frame-options", b"DENY"),
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-opener-policy", b"same-origin"),
    (b"cross-origin-resource-policy", b"same-origin"),
)


def host_name(host_header: str) -> str:
    """The name part of a Host header: `[::1]:8000` -> `::1`, `Example.com:80` -> `example.com`."""
    host = host_header.strip().lower()
    if host.startswith("["):
        return host[1 : host.find("]")] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def allowed_host_names(settings: ServerSettings) -> frozenset[str]:
    """Loopback, the bind address unless it is a wildcard, and `allowed_hosts`."""
    names = set(LOOPBACK_HOSTS) | {h.lower() for h in settings.allowed_hosts}
    if settings.http_host not in ("0.0.0.0", "::", ""):
        names.add(settings.http_host.lower())
    return frozenset(names)


class BodyTooLarge(HTTPException):
    """Raised from `receive` once a body passes its limit. An HTTPException, so that FastAPI's
    body parsing passes it on as a 413 rather than turning it into a 400."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"request body exceeds the limit of {limit} bytes")


class SecurityMiddleware:
    """Host check, streamed body limits, token-before-body on uploads, security headers."""

    def __init__(self, app: App, settings: ServerSettings) -> None:
        self.app = app
        self.settings = settings
        self.hosts = allowed_host_names(settings)
        self.upload_limit = settings.max_upload_bytes + MULTIPART_SLACK

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope["headers"]}
        if "*" not in self.hosts and host_name(headers.get("host", "")) not in self.hosts:
            await _respond(send, 400, "invalid Host header")
            return
        is_upload = scope["method"] == "POST" and scope["path"].rstrip("/") == UPLOAD_PATH
        limit = self.upload_limit if is_upload else MAX_OTHER_BODY
        if is_upload:
            problem = bearer_problem(self.settings, headers.get("authorization"))
            if problem is not None:
                await _respond(send, *problem)
                return
        length = headers.get("content-length", "")
        if length.isdigit() and int(length) > limit:
            await _respond(send, 413, f"request body exceeds the limit of {limit} bytes")
            return
        await self._guarded(scope, receive, send, limit)

    async def _guarded(self, scope: Scope, receive: Receive, send: Send, limit: int) -> None:
        received = 0
        started = False

        async def counting_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit)
            return message

        async def secure_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                message = {**message, "headers": _with_security(message.get("headers", []))}
            await send(message)

        try:
            await self.app(scope, counting_receive, secure_send)
        except BodyTooLarge as exc:
            if started:
                raise
            await _respond(send, exc.status_code, exc.detail)


def _with_security(headers: Iterable[tuple[bytes, bytes]]) -> list[tuple[bytes, bytes]]:
    present = {k.lower() for k, _ in headers}
    return list(headers) + [(k, v) for k, v in SECURITY_HEADERS if k not in present]


async def _respond(
    send: Send, status: int, detail: str, headers: tuple[tuple[bytes, bytes], ...] = ()
) -> None:
    body = json.dumps({"detail": detail}).encode()
    # `connection: close`: the request body (if any) is left unread, and the server should stop
    # receiving it rather than read and discard whatever the client keeps sending.
    base = [
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode()),
        (b"connection", b"close"),
    ]
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": _with_security([*base, *headers]),
        }
    )
    await send({"type": "http.response.body", "body": body})
