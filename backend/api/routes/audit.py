"""The audit log: who corrected or deleted which upload, when."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from backend.api.auth import RequireEngineer
from backend.api.deps import ReadSessionDep
from backend.api.schemas import AuditOut
from backend.services import audit

router = APIRouter(prefix="/audit", tags=["audit"])


@router.get("", response_model=list[AuditOut], dependencies=[RequireEngineer])
def list_audit(
    session: ReadSessionDep, limit: Annotated[int, Query(ge=1, le=1000)] = 100
) -> list[AuditOut]:
    """Newest first."""
    return [AuditOut.model_validate(e) for e in audit.entries(session, limit)]
