"""The 3D view on the app's own origin: viser's client, its websocket proxied, scene control.

``GET /viser/`` serves viser's one-file client; the client opens its websocket at the page's
URL (``/viser``), which is piped to viser's own server on 127.0.0.1, passing the
``viser-v<version>`` subprotocol through on both sides (viser refuses a connection without it).
"""

import asyncio
import base64
import contextlib
import hashlib
import logging
import re
from functools import cache
from importlib import resources
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, RedirectResponse, Response
from pydantic import BaseModel, Field

from backend.api import security_headers
from backend.api.auth import authenticate
from backend.api.deps import DatabaseDep, RowIdField
from backend.models import Upload
from backend.services import signals
from backend.viewer import AEHit, Viewer, from_columns, from_trace
from backend.viewer.animation import hits_from_arrivals
from backend.viewer.geometry import AXES, LINEAR_AXES

log = logging.getLogger("axiswatch.viewer")

client_router = APIRouter(include_in_schema=False)
router = APIRouter(prefix="/viewer", tags=["viewer"])


def get_viewer(request: Request) -> Viewer:
    viewer: Viewer | None = getattr(request.app.state, "viewer", None)
    if viewer is None or viewer.port is None:
        raise HTTPException(503, "the 3D viewer is not running")
    return viewer


ViewerDep = Annotated[Viewer, Depends(get_viewer)]


@cache
def _client_html() -> bytes:
    return resources.files("viser").joinpath("client", "build", "index.html").read_bytes()


@client_router.get("/viser")
def viser_redirect() -> RedirectResponse:
    return RedirectResponse("/viser/")


# viser's one inline script unpacks the client and runs it as a second inline script, whose
# SHA-256 cannot be read from index.html: pinned per viser version. After an upgrade the 3D
# browser test fails and Chromium's console names the hash it wants ("a hash ('sha256-...')").
RUNTIME_SCRIPT_HASHES = {"1.1.1": ("sha256-o/BTEGoB4UnTxqb+3RxwUFQZkWXpqUxouHkbDNrAkqE=",)}


@cache
def _client_csp() -> str:
    """The dashboard's CSP plus the SHA-256 of each inline script of viser's client."""
    import viser

    html = _client_html().decode("utf-8")
    digests = [
        "sha256-" + base64.b64encode(hashlib.sha256(body.encode()).digest()).decode()
        for body in re.findall(r"<script[^>]*>(.*?)</script>", html, flags=re.S)
    ]
    digests += RUNTIME_SCRIPT_HASHES.get(viser.__version__, ())
    hashes = " ".join(f"'{d}'" for d in digests)
    # The client fetches its own inlined assets (wasm, environment map) from data: URLs.
    return security_headers.CSP.replace(
        "script-src 'self' 'unsafe-eval'",
        f"script-src 'self' 'unsafe-eval' 'wasm-unsafe-eval' blob: {hashes}",
    ).replace("connect-src 'self'", "connect-src 'self' data: blob:")


@client_router.get("/viser/")
def viser_client() -> Response:
    """viser's client, one file with its assets inlined (no outside request)."""
    return Response(
        _client_html(),
        media_type="text/html",
        headers={"Cache-Control": "no-cache", "Content-Security-Policy": _client_csp()},
    )


@client_router.websocket("/viser")
async def viser_socket(websocket: WebSocket) -> None:
    """Pipe frames both ways between the browser and viser's own websocket."""
    import websockets

    if authenticate(websocket) is None:  # the scene shows the machine: viewers only
        await websocket.close(code=1008, reason="log in to see the 3D view")
        return
    viewer: Viewer | None = getattr(websocket.app.state, "viewer", None)
    if viewer is None or viewer.port is None:
        await websocket.close(code=1013, reason="the 3D viewer is not running")
        return
    wanted = [p for p in websocket.scope.get("subprotocols", []) if p.startswith("viser-v")]
    try:
        upstream = await websockets.connect(
            f"ws://127.0.0.1:{viewer.port}",
            subprotocols=[websockets.Subprotocol(p) for p in wanted],
            max_size=50 * 1024 * 1024,
            compression=None,
            open_timeout=10,
        )
    except (OSError, websockets.WebSocketException) as exc:
        log.warning("viser websocket proxy: upstream refused: %s", exc)
        await websocket.close(code=1011, reason="3D viewer unreachable")
        return
    await websocket.accept(subprotocol=upstream.subprotocol)

    async def browser_to_viser() -> None:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("bytes")
            await upstream.send(data if data is not None else message.get("text") or "")

    async def viser_to_browser() -> None:
        async for data in upstream:
            if isinstance(data, bytes):
                await websocket.send_bytes(data)
            else:
                await websocket.send_text(data)

    tasks = [asyncio.create_task(browser_to_viser()), asyncio.create_task(viser_to_browser())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(
                asyncio.CancelledError, WebSocketDisconnect, websockets.WebSocketException
            ):
                await task
        await upstream.close()
        # The browser may be gone already (tab closed): nothing left to close then.
        with contextlib.suppress(RuntimeError, WebSocketDisconnect):
            await websocket.close()


# scene control -------------------------------------------------------------------------
class HitIn(BaseModel):
    """An AE hit: where on the screw (``position_m``) or when (``t_s``, on the motion's clock)."""

    axis: Literal["X", "Y1", "Y2", "Z"]
    position_m: float | None = None
    t_s: float | None = None
    amplitude_db: float | None = None


class TraceLoad(BaseModel):
    upload_id: RowIdField
    record: bool = True
    play: bool = True


class AnimationLoad(BaseModel):
    """A motion in SI: ``axes`` maps axis name to positions (m or rad) at times ``t_s`` (s)."""

    label: str = Field("simulation", max_length=120)
    t_s: list[float] = Field(min_length=1, max_length=200_000)
    axes: dict[str, list[float]]
    ae_hits: list[HitIn] = Field(default_factory=list, max_length=5000)
    record: bool = True
    play: bool = True


class PlaybackIn(BaseModel):
    playing: bool | None = None
    t_s: float | None = None
    speed: float | None = Field(None, ge=0.01, le=100.0)


class HealthIn(BaseModel):
    classes: dict[str, Literal["smooth", "normal", "elevated", "high_wear", "unknown"]]


class RecordingOut(BaseModel):
    """A recorded motion (a ``.viser`` file) and where the client plays it from."""

    name: str
    label: str
    duration_s: float
    frames: int
    size_bytes: int
    created_at: str = Field(description="ISO 8601, UTC")
    url: str = Field(description="the file (GET)")
    player_url: str = Field(description="the viser client playing it")


class AnimationOut(BaseModel):
    label: str
    duration_s: float
    axes: list[str]
    n: int = Field(description="samples of the motion")
    ae_hits: int


class PlaybackOut(BaseModel):
    playing: bool
    t_s: float = Field(description="scene clock, s")
    speed: float = Field(description="factor of real time")


class ViewerStateOut(BaseModel):
    """The scene: its nodes, the loaded motion, the playback clock and the current pose."""

    running: bool
    port: int | None
    viser_version: str
    nodes: list[str]
    gantry_nodes: list[str]
    health: dict[str, str] = Field(description="linear axis -> health class")
    animation: AnimationOut | None
    playback: PlaybackOut
    pose: dict[str, float] = Field(description="axis -> position, m | rad")
    frames_sent: int


class ShownOut(ViewerStateOut):
    """The scene after a motion was loaded, with its recording when one was made."""

    recording: RecordingOut | None = None


@router.get("", response_model=ViewerStateOut)
def viewer_state(viewer: ViewerDep) -> dict[str, Any]:
    """The scene: its nodes, the loaded motion, the playback clock and the current pose (SI)."""
    return viewer.state()


@router.post("/trace", response_model=ShownOut, response_model_exclude_unset=True)
def load_trace(body: TraceLoad, db: DatabaseDep, viewer: ViewerDep) -> dict[str, Any]:
    """Move the axes as a stored trace recorded them (best position signal per axis)."""
    with db.read() as session:
        upload = session.get(Upload, body.upload_id)
        if upload is None:
            raise HTTPException(404, f"upload {body.upload_id} not found")
        axis_hint = upload.axis.name if upload.axis is not None else None
        label = f"upload {upload.id}: {upload.original_filename}"
        sigs = signals.load_signals(session, upload.source_upload_id or upload.id)
    if not sigs:
        raise HTTPException(404, f"upload {body.upload_id} has no parsed trace signals")
    try:
        animation = from_trace(sigs, label, axis_hint)
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from exc
    return _show(viewer, animation, body.record, body.play, f"upload-{body.upload_id}")


@router.post("/animation", response_model=ShownOut, response_model_exclude_unset=True)
def load_animation(body: AnimationLoad, viewer: ViewerDep) -> dict[str, Any]:
    """Move the axes along given columns, e.g. a ``POST /simulate`` result converted to SI."""
    unknown = sorted(set(body.axes) - set(AXES))
    if unknown:
        raise HTTPException(422, f"unknown axis {', '.join(unknown)}; the axes are {AXES}")
    try:
        animation = from_columns(body.label, body.t_s, body.axes)
        hits: list[AEHit] = []
        for h in body.ae_hits:
            if h.position_m is not None:
                hits.append(AEHit(h.axis, h.position_m, h.amplitude_db, h.t_s))
            elif h.t_s is not None:
                hits.extend(hits_from_arrivals(animation, h.axis, [h.t_s], [h.amplitude_db]))
            else:
                raise ValueError("an AE hit needs position_m or t_s")
        animation = from_columns(body.label, body.t_s, body.axes, hits)
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from exc
    return _show(viewer, animation, body.record, body.play, body.label)


@router.post("/playback", response_model=ViewerStateOut)
def playback(body: PlaybackIn, viewer: ViewerDep) -> dict[str, Any]:
    """Play, pause, scrub (``t_s``) and speed (factor) of the shared scene clock."""
    viewer.control(playing=body.playing, t_s=body.t_s, speed=body.speed)
    return viewer.state()


@router.post("/health", response_model=ViewerStateOut)
def health_colours(body: HealthIn, viewer: ViewerDep) -> dict[str, Any]:
    """Colour the ballscrews by health class (from the health API of each axis)."""
    unknown = sorted(set(body.classes) - set(LINEAR_AXES))
    if unknown:
        raise HTTPException(422, f"no ballscrew on axis {', '.join(unknown)}")
    viewer.set_health(dict(body.classes))
    return viewer.state()


@router.get("/recordings", response_model=list[RecordingOut])
def list_recordings(viewer: ViewerDep) -> list[dict[str, Any]]:
    """Recorded motions, newest first, each with the URL the viser client plays it from."""
    return [
        {
            **meta,
            "url": f"/api/v1/viewer/recordings/{meta['name']}",
            "player_url": f"/viser/?playbackPath=/api/v1/viewer/recordings/{meta['name']}",
        }
        for meta in viewer.recordings()
    ]


@router.get(
    "/recordings/{name}",
    response_class=FileResponse,
    responses={200: {"content": {"application/octet-stream": {}}, "description": "a .viser file"}},
)
def get_recording(name: str, viewer: ViewerDep) -> FileResponse:
    path = viewer.recording_path(name)
    if path is None:
        raise HTTPException(404, f"no recording {name!r}")
    return FileResponse(path, media_type="application/octet-stream")


def _show(
    viewer: Viewer, animation: Any, record: bool, play: bool, name_hint: str
) -> dict[str, Any]:
    viewer.load(animation, play=play)
    state = viewer.state()
    if record:
        meta = viewer.record(animation, name_hint)
        state["recording"] = {
            **meta,
            "url": f"/api/v1/viewer/recordings/{meta['name']}",
            "player_url": f"/viser/?playbackPath=/api/v1/viewer/recordings/{meta['name']}",
        }
    return state
