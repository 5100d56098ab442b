"""Domain errors: what went wrong, in words, with no HTTP in them.

The API maps each to its status code and error body in one place
(:func:`backend.api.errors.install`); the CLI prints the message.
"""

from __future__ import annotations


class NotFoundError(LookupError):
    """A named or numbered thing does not exist (the message says which)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field
