"""Uploads: receive (streamed to the spool, then one short transaction), list, download."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated, Any
from urllib.parse import quote

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, StreamingResponse
from sqlalchemy import select
from sqlalchemy.orm import joinedload

from backend.api.deps import DatabaseDep, ReadSessionDep, SettingsDep
from backend.api.schemas import UploadCreated, UploadOut
from backend.models import Axis, Machine, Upload
from backend.services import uploads as service
from backend.storage.spool import spool_multipart

router = APIRouter(prefix="/uploads", tags=["uploads"])

_MULTIPART_DOC: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file", "machine"],
                    "properties": {
                        "file": {"type": "string", "format": "binary"},
                        "machine": {"type": "string", "example": "GEISS"},
                        "axis": {"type": "string", "example": "Y1"},
                        "direction": {"type": "string", "enum": ["+", "-"]},
                        "feed_mm_min": {"type": "number", "example": 10000},
                        "recorded_at": {"type": "string", "format": "date-time"},
                        "label": {"type": "string"},
                    },
                }
            }
        },
    }
}


@router.post(
    "",
    status_code=201,
    response_model=UploadCreated,
    openapi_extra=_MULTIPART_DOC,
    responses={200: {"model": UploadCreated, "description": "same content stored before"}},
)
async def create_upload(request: Request, db: DatabaseDep, settings: SettingsDep) -> JSONResponse:
    """Store a file. 201 when new; 200 with the earlier id when the same content exists."""
    spooled = await spool_multipart(
        request.headers.get("content-type"),
        request.headers.get("content-length"),
        request.stream(),
        spool_dir=settings.spool_dir,
        max_bytes=settings.max_upload_bytes,
    )
    try:
        if spooled.file is None:
            raise service.UploadError(422, "multipart part 'file' is required", "file")
        meta = service.parse_meta(spooled.fields)
        upload_id, created = await run_in_threadpool(
            service.store, db, spooled.file, meta, chunk_bytes=settings.blob_chunk_bytes
        )
    finally:
        spooled.discard()
    with db.read() as session:
        upload = session.get_one(Upload, upload_id)
        body = UploadCreated(
            id=upload.id, kind=upload.kind, sha256=upload.sha256, status=upload.status
        )
    return JSONResponse(body.model_dump(), status_code=201 if created else 200)


@router.get("", response_model=list[UploadOut])
def list_uploads(
    session: ReadSessionDep,
    machine: str | None = None,
    axis: str | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0)] = 0,
) -> list[UploadOut]:
    """Newest first."""
    query = select(Upload).options(joinedload(Upload.machine), joinedload(Upload.axis))
    if machine is not None:
        query = query.join(Machine, Upload.machine_id == Machine.id).where(Machine.name == machine)
    if axis is not None:
        query = query.join(Axis, Upload.axis_id == Axis.id).where(Axis.name == axis)
    query = query.order_by(Upload.received_at.desc(), Upload.id.desc()).limit(limit).offset(offset)
    return [UploadOut.of(u) for u in session.scalars(query)]


@router.get("/{upload_id}", response_model=UploadOut)
def get_upload(upload_id: int, session: ReadSessionDep) -> UploadOut:
    upload = session.get(
        Upload, upload_id, options=[joinedload(Upload.machine), joinedload(Upload.axis)]
    )
    if upload is None:
        raise HTTPException(404, f"upload {upload_id} not found")
    return UploadOut.of(upload)


@router.get("/{upload_id}/content", response_class=StreamingResponse)
def download_upload(upload_id: int, db: DatabaseDep) -> StreamingResponse:
    """The stored bytes exactly as received."""
    with db.read() as session:
        upload = session.get(Upload, upload_id)
        if upload is None:
            raise HTTPException(404, f"upload {upload_id} not found")
        name, size = upload.original_filename or f"upload-{upload_id}", upload.size_bytes

    def chunks() -> Iterator[bytes]:
        with db.read() as session:
            yield from service.iter_content(session, upload_id)

    return StreamingResponse(
        chunks(),
        media_type="application/octet-stream",
        headers={
            "Content-Length": str(size),
            "Content-Disposition": f"attachment; filename*=UTF-8''{quote(name)}",
        },
    )
