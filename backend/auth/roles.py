"""Who may do what. ``uploader`` (machine tokens) may only upload; the others nest."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Role = Literal["uploader", "viewer", "engineer", "admin"]
USER_ROLES: tuple[Role, ...] = ("viewer", "engineer", "admin")
TOKEN_ROLES: tuple[Role, ...] = ("uploader", "viewer", "engineer", "admin")
RANK = {"uploader": 0, "viewer": 1, "engineer": 2, "admin": 3}


@dataclass(frozen=True)
class Principal:
    """The caller of a request.

    ``kind`` says how it was authenticated; ``machines`` limits an uploader token to some
    machines (None: all); ``csrf`` is the session's CSRF token (browser sessions only).
    """

    kind: Literal["session", "token", "local"]
    name: str
    role: Role
    machines: tuple[str, ...] | None = None
    csrf: str | None = None

    def at_least(self, role: Role) -> bool:
        return self.role != "uploader" and RANK[self.role] >= RANK[role]

    def may_upload_to(self, machine: str) -> bool:
        if self.role == "uploader":
            return self.machines is None or machine in self.machines
        return self.at_least("engineer")
