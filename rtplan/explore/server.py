"""The explorer's local server: the page and its scripts from the package (nothing from a
CDN), and the JSON API of :mod:`rtplan.explore.api` (Starlette, served by uvicorn: the extra
``[web]``).

Routes: ``GET /`` the page, ``GET /static/...`` its script and style, ``GET /api/model`` the
model and its controls; ``POST`` with a JSON body ``{"edits": {...}, ...}``: ``/api/solve``,
``/api/session``, the downloads ``/api/model-file``, ``/api/strategy-file``, ``/api/drn``,
``/api/map-png``, and the background answers ``/api/pareto`` and ``/api/rule`` (with the
page's ``tab``: :mod:`rtplan.explore.jobs`; a newer request of the same page cancels the
older, which answers 409). A fault in a request is a 400 whose JSON names the field and the
fault; a body that is not JSON, too large, or of another method is a 4xx too.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

from ..mdp.errors import OptionError
from ..model import PwdModel
from .api import Explorer, RequestError, pareto_of, rule_of
from .jobs import Busy, Jobs, Superseded

STATIC = Path(__file__).with_name("static")
MAX_BODY = 1 << 20          # 1 MiB: an edit set is a few kB
WATCH_SECONDS = 0.2         # how often a background request checks that its page still waits


def missing_extra() -> OptionError:
    return OptionError("explore", "web", "needs the extra [web]: pip install 'rtplan[web]' "
                       "(Starlette and uvicorn)")


def app(model: PwdModel):
    """The Starlette application over ``model``."""
    try:
        from anyio import create_task_group, sleep, to_thread
        from starlette.applications import Starlette
        from starlette.exceptions import HTTPException
        from starlette.requests import Request
        from starlette.responses import FileResponse, JSONResponse, PlainTextResponse, Response
        from starlette.routing import Mount, Route
        from starlette.staticfiles import StaticFiles
    except ImportError:
        raise missing_extra() from None
    explorer = Explorer(model)
    jobs = Jobs()

    async def body_of(request: Request):
        raw = await request.body()
        if len(raw) > MAX_BODY:
            raise RequestError("body", f"is larger than {MAX_BODY} bytes")
        try:
            return json.loads(raw or b"{}")
        except (ValueError, UnicodeDecodeError) as exc:
            raise RequestError("body", f"is not JSON ({exc})") from None

    def answer(compute, media_type: str | None = None):
        """An endpoint answering ``compute(body)``: JSON, or text or bytes of
        ``media_type``."""
        async def endpoint(request: Request):
            try:
                result = compute(await body_of(request))
            except RequestError as exc:
                return JSONResponse(exc.as_dict(), status_code=400)
            if media_type is None:
                return JSONResponse(result)
            if isinstance(result, bytes):
                return Response(result, media_type=media_type)
            return PlainTextResponse(result, media_type=media_type)
        return endpoint

    def background(kind: str, compute):
        """An endpoint answering ``compute(edited model)`` as a job of the page's tab; a page
        that goes away (its request aborted) has its job cancelled."""
        async def endpoint(request: Request):
            try:
                body = await body_of(request)
                edited, tab = explorer.edited(body), explorer.tab(body)
                result = await watched(request, tab, kind, compute, edited)
            except RequestError as exc:
                return JSONResponse(exc.as_dict(), status_code=400)
            except Superseded:
                return JSONResponse({"error": {"field": "tab", "fault": "superseded by a "
                                               "newer change on this page"}}, status_code=409)
            except Busy as exc:
                return JSONResponse({"error": {"field": "tab", "fault": str(exc)}},
                                    status_code=429)
            return JSONResponse(result)
        return endpoint

    async def watched(request: Request, tab: str, kind: str, compute, edited):
        """The job's answer, its request watched meanwhile: a disconnect cancels the job."""
        async def watch(scope) -> None:
            while not await request.is_disconnected():
                await sleep(WATCH_SECONDS)
            jobs.cancel(tab, kind)
            scope.cancel()

        answer: list = []

        async def work(scope) -> None:
            try:
                answer.append((True, await to_thread.run_sync(jobs.run, tab, kind, compute,
                                                              edited)))
            except (Superseded, Busy, RequestError) as exc:
                answer.append((False, exc))
            scope.cancel()

        async with create_task_group() as group:
            group.start_soon(watch, group.cancel_scope)
            group.start_soon(work, group.cancel_scope)
        if not answer:
            raise Superseded()
        done, value = answer[0]
        if not done:
            raise value
        return value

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
              Route("/api/model-file", answer(explorer.model_file, "application/toml"),
                    methods=["POST"]),
              Route("/api/strategy-file", answer(explorer.strategy_file, "application/json"),
                    methods=["POST"]),
              Route("/api/drn", answer(explorer.drn, "text/plain"), methods=["POST"]),
              Route("/api/map-png", answer(explorer.map_png, "image/png"), methods=["POST"]),
              Route("/api/pareto", background("pareto", pareto_of), methods=["POST"]),
              Route("/api/rule", background("rule", rule_of), methods=["POST"]),
              Mount("/static", StaticFiles(directory=STATIC))]

    @contextlib.asynccontextmanager
    async def lifespan(_):
        # the first solve of a process loads the compiled loops and the modules a solve
        # imports (~0.5 s): done before the first request, not during the first page load
        await to_thread.run_sync(explorer.solve, {})
        try:
            yield
        finally:
            jobs.stop()

    return Starlette(routes=routes, exception_handlers={HTTPException: refused},
                     lifespan=lifespan)


@contextlib.contextmanager
def serving(model: PwdModel, host: str = "127.0.0.1"):
    """The explorer over ``model`` on a free port of ``host``, served by uvicorn in a thread
    of this process until the block ends (for tests, benchmarks and notebooks); yields its
    address."""
    import socket
    import threading
    import time
    try:
        import uvicorn
    except ImportError:
        raise missing_extra() from None
    with socket.socket() as s:
        s.bind((host, 0))
        port = s.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app(model), host=host, port=port,
                                           log_level="error"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started and thread.is_alive():
        time.sleep(0.02)
    try:
        yield f"http://{host}:{port}"
    finally:
        server.should_exit = True
        thread.join(10)
