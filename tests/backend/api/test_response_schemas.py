"""Every JSON route documents its answer: ``/docs`` shows a schema, not ``{}`` or a free
``object``, for each 2xx JSON response (issue 16: one schema for stored JSON, API, docs).

Routes that answer with a file, a stream or HTML declare that content type and are not JSON
routes here. The app is built with :func:`backend.app.create_app`, not started: the OpenAPI
document is made from the routes alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from backend.app import create_app
from backend.settings import Settings

# JSON routes of modules outside this change that still answer without a response model:
# each is listed until its model lands, and test_pending_routes_are_still_pending then
# says to take it off (so the list can only shrink).
PENDING: set[tuple[str, str]] = set()


def documented(schema: dict[str, Any] | None) -> bool:
    """Whether a response schema says what the answer holds: a model (``$ref``), named
    properties, a typed scalar, or lists / maps / unions of those. ``{}`` (no model) and a
    bare ``object`` (``dict[str, Any]``) say nothing."""
    if not schema:
        return False
    if "$ref" in schema or "properties" in schema:
        return True
    for key in ("anyOf", "oneOf", "allOf"):
        if key in schema:
            alternatives = [s for s in schema[key] if s.get("type") != "null"]
            return bool(alternatives) and all(documented(s) for s in alternatives)
    kind = schema.get("type")
    if kind == "array":
        return documented(schema.get("items"))
    if kind == "object":
        values = schema.get("additionalProperties")
        return isinstance(values, dict) and documented(values)
    return kind in ("string", "number", "integer", "boolean")


def undocumented_json_routes(openapi: dict[str, Any]) -> set[tuple[str, str]]:
    """``(method, path)`` of every operation with a 2xx JSON response that is not documented."""
    out = set()
    for path, operations in openapi["paths"].items():
        for method, operation in operations.items():
            for status, response in operation.get("responses", {}).items():
                json = response.get("content", {}).get("application/json")
                if not status.startswith("2") or json is None:
                    continue  # no answer (204), or a file / stream / HTML
                if not documented(json.get("schema")):
                    out.add((method, path))
    return out


@pytest.fixture(scope="module")
def openapi(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    data: Path = tmp_path_factory.mktemp("schemas")
    return create_app(Settings(data_dir=data, viewer_enabled=False)).openapi()


def test_every_json_route_has_a_response_schema(openapi: dict[str, Any]) -> None:
    missing = undocumented_json_routes(openapi) - PENDING
    assert not missing, "JSON routes without a response model: " + ", ".join(
        f"{m.upper()} {p}" for m, p in sorted(missing, key=lambda r: r[1])
    )


def test_pending_routes_are_still_pending(openapi: dict[str, Any]) -> None:
    done = PENDING - undocumented_json_routes(openapi)
    assert not done, "documented now, take off PENDING: " + ", ".join(
        f"{m.upper()} {p}" for m, p in sorted(done, key=lambda r: r[1])
    )


def test_the_check_sees_what_docs_would_not_document() -> None:
    """The checker itself: a free dict, an empty schema and a list of free dicts fail; a
    model, a list of models, a map to models and a nullable model pass."""
    ref = {"$ref": "#/components/schemas/X"}
    free = {"type": "object", "additionalProperties": True}
    assert not documented({}) and not documented(None) and not documented(free)
    assert not documented({"type": "array", "items": free})
    assert not documented({"anyOf": [free, {"type": "null"}]})
    assert documented(ref) and documented({"type": "array", "items": ref})
    assert documented({"type": "object", "additionalProperties": ref})
    assert documented({"anyOf": [ref, {"type": "null"}]})


def test_the_stored_payloads_are_the_documented_schemas(openapi: dict[str, Any]) -> None:
    """The payload models the services store are the ones the docs show for their routes."""
    paths = openapi["paths"]
    ok = paths["/api/v1/uploads/{upload_id}/features"]["get"]["responses"]["200"]
    assert ok["content"]["application/json"]["schema"] == {
        "$ref": "#/components/schemas/AEFeaturesPayload"
    }
    schemas = openapi["components"]["schemas"]
    assert {"AEFeaturesPayload", "AERecord", "AEHit", "AEBand", "ComparisonOut"} <= set(schemas)
    assert {"f_lo_hz", "f_hi_hz", "energy"} == set(schemas["AEBand"]["properties"])
