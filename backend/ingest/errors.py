"""The one error type every ingest parser raises for bad input."""


class IngestError(ValueError):
    """A file that cannot be accepted, with the HTTP status the API should answer.

    Parameters
    ----------
    message
        What is wrong, naming the field, line, record or signal that failed.
    status_code
        415 when the content is not the format it claims (or no known format),
        422 when it is the format but its content is invalid, 413 when too large.
    field
        The form field that fixes it (``axis_map``, ``columns`` ...); default ``file``.
    """

    def __init__(self, message: str, status_code: int = 422, field: str = "file") -> None:
        super().__init__(message)
        self.message = message
        self.status_code = status_code
        self.field = field
