from importlib.metadata import version

import httpx


def test_health_reports_ok_version_and_database(client: httpx.Client) -> None:
    response = client.get("/api/v1/health")
    assert response.status_code == 200
    assert response.json() == {"status": "ok", "version": version("axiswatch"), "database": "ok"}


def test_openapi_docs_describe_the_upload_form(client: httpx.Client) -> None:
    assert client.get("/docs").status_code == 200
    spec = client.get("/openapi.json").json()
    body = spec["paths"]["/api/v1/uploads"]["post"]["requestBody"]["content"]
    fields = body["multipart/form-data"]["schema"]["properties"]
    assert {"file", "machine", "axis", "direction", "feed_mm_min", "recorded_at"} <= set(fields)


def test_unknown_route_is_json_404(client: httpx.Client) -> None:
    response = client.get("/api/v1/nothing-here")
    assert response.status_code == 404
    assert "detail" in response.json()
