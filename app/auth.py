"""The access token (docs/architecture.md, docs/security.md), and the Origin check for WebSockets."""

from __future__ import annotations

import ipaddress
import os
import secrets

from fastapi import HTTPException, Request, WebSocket

from errors import SmilError


class InsecureBindError(SmilError, ValueError):
    pass


def resolve_token(host: str) -> tuple[str, bool]:
    """(token, generated): SMIL_TOKEN, or a fresh one, which only loopback may use."""
    token = os.environ.get("SMIL_TOKEN")
    if token:
        return token, False
    if not is_loopback(host):
        raise InsecureBindError(
            f"refusing to listen on {host} with a generated token: anyone on that network "
            f"could drive the robot. Set SMIL_TOKEN to a secret of your own (and share it "
            f"only with the people who may drive), or bind to 127.0.0.1.")
    return secrets.token_urlsafe(18), True


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


# Pages a browser opens by URL, where it cannot send a header: only these (and the
# WebSockets) take the token from the query string. Everything else needs the header, so a
# leaked page URL cannot drive a body-less POST from another site.
QUERY_TOKEN_PAGES = frozenset({"/", "/docs", "/openapi.json"})


class Guard:
    """Checks the token on requests and WebSockets, and the Origin of WebSockets."""

    def __init__(self, token: str, allowed_origins: set[str]):
        self.token = token
        self.allowed_origins = allowed_origins

    def valid(self, presented: str | None) -> bool:
        # as bytes: compare_digest refuses str with non-ASCII characters
        return presented is not None and secrets.compare_digest(
            presented.encode("utf-8", "surrogateescape"), self.token.encode())

    def presented(self, headers, query=None) -> str | None:
        """The bearer token of the headers, else the `token` query parameter if given."""
        auth = headers.get("authorization", "")
        if auth[:7].lower() == "bearer ":
            return auth[7:].strip()
        return None if query is None else query.get("token")

    def require(self, request: Request) -> None:
        """FastAPI dependency for every /api route but health."""
        page = request.method in ("GET", "HEAD") and request.url.path in QUERY_TOKEN_PAGES
        if not self.valid(self.presented(request.headers, request.query_params if page else None)):
            raise HTTPException(401, "missing or wrong access token: use the URL printed by "
                                     "`smil serve`, or send 'Authorization: Bearer <token>'")

    def websocket_refusal(self, ws: WebSocket) -> str | None:
        """Why this WebSocket may not connect, or None."""
        origin = ws.headers.get("origin")
        if origin is not None and origin not in self.allowed_origins:
            return f"origin {origin} is not allowed"
        if not self.valid(self.presented(ws.headers, ws.query_params)):
            return "missing or wrong access token"
        return None


def origins_for(host: str, port: int) -> set[str]:
    """The page's own origins: a browser on this server's page sends one of these."""
    names = {host, "127.0.0.1", "localhost"} if is_loopback(host) else {host}
    return {f"http://{n}:{port}" for n in names}
