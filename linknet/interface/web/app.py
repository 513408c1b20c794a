"""The web app of ``linknet serve``: a JSON API over :mod:`linknet.interface.web.session` and the
page (plain HTML, SVG and JavaScript in ``static/``, nothing fetched from the network).

API (every error is an HTTP 4xx with ``{"error": "one line"}``; the server and the session go on):

- ``POST /api/sessions`` (multipart ``files``: an image and/or a ``NAME.json`` of ``linknet
  recognize``, optionally a SPEC label): a new session, its view.
- ``GET /api/sessions/{id}``: the view (candidates, the top answers, the step counter and, with a
  label, the minimum steps). ``GET /api/sessions/{id}/image``: the picture.
- ``POST /api/sessions/{id}/corrections`` (``{"kind": ..., "joint", "x", "y", "i", "j"}``): one
  correction (or ``undo``), re-solved with every correction held fixed; the new view.
- ``GET /api/sessions/{id}/motion?rank=1&crank=G,M``: the answer moving (frames and paths).
- ``GET /api/sessions/{id}/export/{kind}?rank=1&crank=G,M``: ``json``, ``png``, ``gif``,
  ``csv``, ``py`` or ``label``, as a download.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile

from linknet.errors import LinknetError
from linknet.interface.web.session import MAX_UPLOAD_BYTES, SessionNotFound, SessionStore

STATIC = Path(__file__).resolve().parent / "static"
MEDIA = {"json": "application/json", "png": "image/png", "gif": "image/gif", "csv": "text/csv",
         "py": "text/x-python", "label": "application/json"}


def create_app(model, workdir: str | os.PathLike, max_age_hours: float = 12.0) -> FastAPI:
    """The app: one :class:`SessionStore` in ``workdir`` around ``model``."""
    store = SessionStore(workdir, model, max_age_hours)
    app = FastAPI(title="linknet serve", docs_url=None, redoc_url=None, openapi_url=None)
    app.state.store = store

    @app.exception_handler(LinknetError)
    async def _user_error(request: Request, exc: LinknetError):
        return JSONResponse({"error": str(exc)}, status_code=404 if isinstance(exc, SessionNotFound) else 400)

    @app.exception_handler(RequestValidationError)
    async def _bad_request(request: Request, exc: RequestValidationError):
        first = (exc.errors() or [{}])[0]
        where = ".".join(str(v) for v in first.get("loc", ()) if v != "body")
        return JSONResponse({"error": f"bad request: {where or 'body'}: {first.get('msg', 'invalid')}"},
                            status_code=400)

    @app.get("/")
    def index():
        return FileResponse(STATIC / "index.html", media_type="text/html")

    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.post("/api/sessions")
    async def upload(request: Request):
        length = int(request.headers.get("content-length") or 0)
        if length > 2 * MAX_UPLOAD_BYTES + 2**20:
            return JSONResponse({"error": f"upload of {length / 2**20:.1f} MB is over the limit of "
                                          f"{MAX_UPLOAD_BYTES // 2**20} MB"}, status_code=413)
        try:
            form = await request.form(max_part_size=MAX_UPLOAD_BYTES + 1)
        except Exception as e:  # the multipart parser's own errors: a malformed or too large upload
            return JSONResponse({"error": f"cannot read the upload ({' '.join(str(e).split())[:100]})"},
                                status_code=400)
        files = []
        for item in form.getlist("files"):
            if not isinstance(item, UploadFile):
                continue
            data = await item.read(MAX_UPLOAD_BYTES + 1)
            if len(data) > MAX_UPLOAD_BYTES:
                return JSONResponse({"error": f"{item.filename}: over the limit of {MAX_UPLOAD_BYTES // 2**20} MB"},
                                    status_code=413)
            files.append((item.filename or "upload", data))
        if not files:
            return JSONResponse({"error": "no file in the upload (send multipart 'files')"}, status_code=400)
        session = await run_in_threadpool(store.create, files)
        return session.view()

    @app.get("/api/sessions/{sid}")
    def view(sid: str):
        return store.get(sid).view()

    @app.get("/api/sessions/{sid}/image")
    def image(sid: str):
        path = store.get(sid).view_image()
        if path is None:
            return JSONResponse({"error": "this session has no image (a recognition file alone)"}, status_code=404)
        return FileResponse(path, media_type="image/png")

    @app.post("/api/sessions/{sid}/corrections")
    def correct(sid: str, body: dict):
        session = store.get(sid)
        kind = body.get("kind")
        return session.correct(kind, joint=body.get("joint"), x=body.get("x"), y=body.get("y"),
                               i=body.get("i"), j=body.get("j"))

    @app.get("/api/sessions/{sid}/motion")
    def motion(sid: str, rank: int = 1, crank: str | None = None):
        return store.get(sid).motion(rank, crank or None)

    @app.get("/api/sessions/{sid}/export/{kind}")
    def export(sid: str, kind: str, rank: int = 1, crank: str | None = None):
        path = store.get(sid).export(kind, rank, crank or None)
        return FileResponse(path, media_type=MEDIA.get(kind, "application/octet-stream"), filename=path.name)

    return app


@contextlib.contextmanager
def background_server(app: FastAPI, host: str = "127.0.0.1", port: int | None = None):
    """Run ``app`` under uvicorn in a thread of this process (tests, benchmarks); yields its URL.
    ``port`` None: a free one."""
    import socket
    import threading
    import time

    import uvicorn

    if port is None:
        with socket.socket() as s:
            s.bind((host, 0))
            port = s.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host=host, port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError(f"the server did not start on {host}:{port}")
        time.sleep(0.02)
    try:
        yield f"http://{host}:{port}"
    finally:
        server.should_exit = True
        thread.join(10)
