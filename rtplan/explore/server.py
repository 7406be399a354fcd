"""The explorer's local server: the page and its scripts from the package (nothing from a
CDN), and the JSON API of :mod:`rtplan.explore.api` (Starlette, served by uvicorn: the extra
``[web]``).

Routes: ``GET /`` the page, ``GET /static/...`` its script and style, ``GET /api/model`` the
model and its controls, ``POST /api/solve``, ``/api/session``, ``/api/model-file`` with a JSON
body ``{"edits": {...}, ...}``. A fault in a request is a 400 whose JSON names the field and
the fault; a body that is not JSON, too large, or of another method is a 4xx too.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..mdp.errors import OptionError
from ..model import PwdModel
from .api import Explorer, RequestError

STATIC = Path(__file__).with_name("static")
MAX_BODY = 1 << 20          # 1 MiB: an edit set is a few kB


def missing_extra() -> OptionError:
    return OptionError("explore", "web", "needs the extra [web]: pip install 'rtplan[web]' "
                       "(Starlette and uvicorn)")


def app(model: PwdModel):
    """The Starlette application over ``model``."""
    try:
        from starlette.applications import Starlette
        from starlette.exceptions import HTTPException
        from starlette.requests import Request
        from starlette.responses import FileResponse, JSONResponse, PlainTextResponse
        from starlette.routing import Mount, Route
        from starlette.staticfiles import StaticFiles
    except ImportError:
        raise missing_extra() from None
    explorer = Explorer(model)

    async def body_of(request: Request):
        raw = await request.body()
        if len(raw) > MAX_BODY:
            raise RequestError("body", f"is larger than {MAX_BODY} bytes")
        try:
            return json.loads(raw or b"{}")
        except (ValueError, UnicodeDecodeError) as exc:
            raise RequestError("body", f"is not JSON ({exc})") from None

    def answer(compute, text: bool = False):
        async def endpoint(request: Request):
            try:
                result = compute(await body_of(request))
            except RequestError as exc:
                return JSONResponse(exc.as_dict(), status_code=400)
            if text:
                return PlainTextResponse(result, media_type="application/toml")
            return JSONResponse(result)
        return endpoint

    async def page(request: Request):
        return FileResponse(STATIC / "index.html")

    async def described(request: Request):
        return JSONResponse(explorer.describe())

    async def refused(request: Request, exc: Exception):
        assert isinstance(exc, HTTPException)
        return JSONResponse({"error": {"field": "path", "fault": exc.detail}},
                            status_code=exc.status_code)

    routes = [Route("/", page), Route("/api/model", described),
              Route("/api/solve", answer(explorer.solve), methods=["POST"]),
              Route("/api/session", answer(explorer.session), methods=["POST"]),
              Route("/api/model-file", answer(explorer.model_file, text=True),
                    methods=["POST"]),
              Mount("/static", StaticFiles(directory=STATIC))]
    return Starlette(routes=routes, exception_handlers={HTTPException: refused})
