"""Property-based checks of every route against the app's own ``/openapi.json``
(schemathesis, when installed), every check on, conformance included: no server error,
documented status codes and content types, responses that match their schemas,
schema-valid requests accepted (or answered with a documented 404 or 422) and
schema-invalid ones (``until=0.5``, a string for an integer) rejected. Driven through
schemathesis's Python API (its pytest plugin does not run under pytest 9)."""

from __future__ import annotations

import pytest
from api_helpers import Seeded

from gaitwatch.api.server import ApiServer

schemathesis = pytest.importorskip("schemathesis")
hypothesis = pytest.importorskip("hypothesis")
from schemathesis import GenerationMode  # noqa: E402
from schemathesis.config import SchemathesisConfig  # noqa: E402

OPERATIONS = [
    "GET /health",
    "GET /api/v1/episodes",
    "GET /api/v1/episodes/{episode_id}",
    "GET /api/v1/summary",
    "GET /api/v1/balance",
    "GET /api/v1/reports/nightly",
    "GET /api/v1/trends",
    "GET /api/v1/reports/nightly/html",
]
# A schema-valid request can still name no episode (404) or hold values the schema cannot
# express (``until`` before ``since``, a cursor the API never gave): those get the
# documented 404 or 422 with a message, which is acceptance, not a rejected valid request.
CONFIG = {
    "checks": {"positive_data_acceptance": {"expected-statuses": ["2xx", "404", "422"]}},
}


@pytest.fixture(scope="module")
def openapi(server: ApiServer, seeded: Seeded) -> object:
    config = SchemathesisConfig.from_dict(CONFIG)
    return schemathesis.openapi.from_url(
        f"{server.url}/openapi.json",
        config=config,
        headers={"Authorization": f"Bearer {seeded.token}"},
    )


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
@pytest.mark.parametrize("label", OPERATIONS)
def test_route_conforms_to_its_openapi(
    label: str, mode: GenerationMode, openapi: object, seeded: Seeded
) -> None:
    operation = openapi.find_operation_by_label(label)  # type: ignore[attr-defined]
    assert operation is not None, label
    headers = {"Authorization": f"Bearer {seeded.token}"}

    @hypothesis.given(case=operation.as_strategy(generation_mode=mode))
    @hypothesis.settings(
        max_examples=15,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(hypothesis.HealthCheck),
    )
    def check(case: object) -> None:
        case.call_and_validate(headers=headers)  # type: ignore[attr-defined]

    try:
        check()
    except hypothesis.errors.Unsatisfiable:
        pytest.skip(f"{label} has no parameter to make invalid")
