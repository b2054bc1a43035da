"""What every request meets before and after its route: bodies bounded in size, validation
errors that name the field without echoing what was sent, and no unexpected exception
reaching the client as a bare 500 that drops its keep-alive connection.

The routes' models derive from `StrictBody`: unknown keys, NaN and infinities are refused
(a non-finite float passes `ge`/`le` checks in some places and breaks JSON everywhere).
"""

from __future__ import annotations

import json
import logging
from typing import Annotated

from fastapi import HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field

log = logging.getLogger(__name__)

MAX_BODY_BYTES = 64 * 1024  # every JSON body the API takes is far smaller
MAX_DETAIL_CHARS = 2000
SEED_MAX = 2**32 - 1  # numpy's generators and every catalog column hold it
INDEX_MAX = 2**31 - 1  # frame numbers and counts: a signed 32-bit column anywhere

Seed = Annotated[int, Field(ge=0, le=SEED_MAX)]
FrameIndex = Annotated[int, Field(ge=0, le=INDEX_MAX)]
Name = Annotated[str, Field(min_length=1, max_length=200)]


class StrictBody(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def error_detail(errors) -> str:
    """`where: what` for each error, the input never repeated (it may be huge, non-finite
    or not text at all)."""
    parts = []
    for err in errors:
        where = list(err.get("loc", ()))
        if len(where) > 1 and where[0] in ("body", "query", "path"):
            where = where[1:]  # "max_throttle: ...", not "body.max_throttle: ..."
        loc = ".".join(str(x) for x in where) or "body"
        parts.append(f"{loc}: {err.get('msg', 'invalid')}")
    text = "; ".join(parts)
    return text if len(text) <= MAX_DETAIL_CHARS else text[:MAX_DETAIL_CHARS] + "…"


async def validation_error(_request: Request, e: RequestValidationError) -> JSONResponse:
    return JSONResponse({"detail": error_detail(e.errors())}, status_code=422)


class BodyLimit:
    """Refuse request bodies over `limit` bytes with 413 (declared or streamed), except on
    the routes in `exempt`, which bound their own (a checkpoint upload)."""

    def __init__(self, app, limit: int = MAX_BODY_BYTES, exempt: tuple[tuple[str, str], ...] = ()):
        self.app, self.limit, self.exempt = app, limit, set(exempt)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or (scope["method"], scope["path"]) in self.exempt:
            return await self.app(scope, receive, send)
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > self.limit):
            return await _send_json(send, 413, f"request body over {self.limit} bytes")
        seen = 0

        async def limited():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:  # the route answers it as any HTTPException
                    raise HTTPException(413, f"request body over {self.limit} bytes")
            return message

        await self.app(scope, limited, send)


class CatchAll:
    """The last line: an exception no route handled is logged with its traceback and
    answered as a JSON 500 that keeps the connection usable (Starlette's own handler
    re-raises, and the server then resets the connection)."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        started = False

        async def tracking(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, tracking)
        except Exception as e:
            log.exception("%s %s failed", scope["method"], scope["path"])
            if not started:
                await _send_json(send, 500, f"internal error ({type(e).__name__}); the server "
                                            "log has the details")


async def _send_json(send, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})
