"""Property-based checks of every route against the app's own ``/openapi.json``
(schemathesis, when installed): no server error, documented status codes and content
types, responses that match their schemas. Driven through schemathesis's Python API
(its pytest plugin does not run under pytest 9)."""

from __future__ import annotations

import pytest
from api_helpers import Seeded

from gaitwatch.api.server import ApiServer

schemathesis = pytest.importorskip("schemathesis")
hypothesis = pytest.importorskip("hypothesis")
from schemathesis.specs.openapi.checks import positive_data_acceptance  # noqa: E402

OPERATIONS = [
    "GET /health",
    "GET /api/v1/episodes",
    "GET /api/v1/episodes/{episode_id}",
    "GET /api/v1/summary",
    "GET /api/v1/balance",
    "GET /api/v1/reports/nightly",
]


@pytest.fixture(scope="module")
def openapi(server: ApiServer) -> object:
    return schemathesis.openapi.from_url(f"{server.url}/openapi.json")


@pytest.mark.parametrize("label", OPERATIONS)
def test_route_conforms_to_its_openapi(label: str, openapi: object, seeded: Seeded) -> None:
    operation = openapi.find_operation_by_label(label)  # type: ignore[attr-defined]
    assert operation is not None, label
    headers = {"Authorization": f"Bearer {seeded.token}"}
    # Schema-valid is not always valid: ``until`` before ``since`` or a made-up cursor get a
    # deliberate 422 with a message, which this one check would call a rejected valid request.
    excluded = [positive_data_acceptance]

    @hypothesis.given(case=operation.as_strategy())
    @hypothesis.settings(
        max_examples=15,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(hypothesis.HealthCheck),
    )
    def check(case: object) -> None:
        case.call_and_validate(headers=headers, excluded_checks=excluded)  # type: ignore[attr-defined]

    check()
