"""The 3D view through the app. viser's own server listens on loopback only, on a port of
the OS's choosing; its page and its socket reach the browser through these routes, behind
the same token and Origin check as the rest of the API, on the app's port.

The page is viser's built client (one HTML file in the viser package); it is told where
its socket is by viser's `?websocket=` parameter, which the drive page sets to
`/viser/ws?token=...`. The socket relays messages both ways, binary and text, as they are.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from pathlib import Path

import viser
import websockets
from fastapi import APIRouter, Request, WebSocket
from fastapi.responses import FileResponse, HTMLResponse

from app.auth import Guard

VISER_PAGE = Path(viser.__file__).parent / "client" / "build" / "index.html"
MAX_MESSAGE = 50 * 1024 * 1024  # as viser's own server allows


def router(guard: Guard, upstream_port: Callable[[], int | None]) -> APIRouter:
    r = APIRouter(include_in_schema=False)

    @r.get("/viser/", response_class=HTMLResponse)
    def page(request: Request):
        if not guard.valid(guard.presented(request.headers, request.query_params)):
            return HTMLResponse("<p>Open the 3D view from the SMIL Studio page.</p>", status_code=401)
        if upstream_port() is None:
            return HTMLResponse("<p>The 3D view is off (smil serve --no-viser).</p>", status_code=404)
        return FileResponse(VISER_PAGE)

    @r.websocket("/viser/ws")
    async def socket(ws: WebSocket):
        refusal = guard.websocket_refusal(ws)
        port = upstream_port()
        if refusal or port is None:
            await ws.close(code=1008, reason=refusal or "the 3D view is off")
            return
        protocols = list(ws.scope.get("subprotocols") or [])
        try:
            upstream = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=protocols,
                                                max_size=MAX_MESSAGE, compression=None,
                                                open_timeout=5)
        except (OSError, websockets.WebSocketException, TimeoutError):
            await ws.close(code=1011, reason="the 3D view is not running")
            return
        await ws.accept(subprotocol=upstream.subprotocol)
        async with upstream:
            await _relay(ws, upstream)

    return r


async def _relay(client: WebSocket, upstream) -> None:
    """Both directions until either side closes; then the other is closed too."""

    async def down():
        async for message in upstream:
            if isinstance(message, bytes):
                await client.send_bytes(message)
            else:
                await client.send_text(message)

    async def up():
        while True:
            message = await client.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("bytes")
            await upstream.send(data if data is not None else message.get("text") or "")

    tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(BaseException):
                await t
        with contextlib.suppress(Exception):
            await client.close()
