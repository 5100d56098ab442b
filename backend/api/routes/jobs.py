"""The processing queue."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from sqlalchemy import select

from backend.api.deps import ReadSessionDep
from backend.api.schemas import JobOut
from backend.models import Job
from backend.states import JobStatus

router = APIRouter(prefix="/jobs", tags=["jobs"])


@router.get("", response_model=list[JobOut])
def list_jobs(
    session: ReadSessionDep,
    status: JobStatus | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> list[JobOut]:
    """Running first, then queued in the order they will run, then the newest finished."""
    query = select(Job)
    if status is not None:
        query = query.where(Job.status == status)
    jobs = session.scalars(query.order_by(Job.id.desc()).limit(limit)).all()
    order: dict[str, int] = {
        JobStatus.PROCESSING: 0,
        JobStatus.QUEUED: 1,
        JobStatus.FAILED: 2,
        JobStatus.DONE: 3,
    }
    jobs = sorted(
        jobs, key=lambda j: (order[j.status], j.id if j.status == JobStatus.QUEUED else -j.id)
    )
    return [JobOut.of(j) for j in jobs]
