"""Contract tests: schemathesis drives every operation from the served OpenAPI document.

All default checks (no server error, status codes, content types, headers and
response bodies conform to the spec, positive and negative data, unsupported
methods, ...), a fixed seed and a bounded number of examples per operation.

One check is configured, not disabled: ``positive_data_acceptance`` also
accepts 413 and 422 for schema-valid data, because JSON Schema cannot say what
the service checks beyond it: strictly increasing sample times, per-sample
lists as long as the trajectory, backend names that are installed, and the
sample limit (lowered here to keep generated trajectories cheap).
"""

from __future__ import annotations

import zlib
from collections import Counter, defaultdict

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.config import SchemathesisConfig
from tests_service_helpers import CONTRACT_EXAMPLES, CONTRACT_SEED, make_contract_app

from planner.backends import available_backends

CONFIG = SchemathesisConfig.from_str(f"""
seed = {CONTRACT_SEED}

[generation]
max-examples = {CONTRACT_EXAMPLES}

[checks.positive_data_acceptance]
expected-statuses = ["2xx", "413", "422"]
""")

schema = schemathesis.openapi.from_asgi("/openapi.json", make_contract_app(), config=CONFIG)
STATUSES: dict[str, Counter] = defaultdict(Counter)


@schema.parametrize()
@settings(max_examples=CONTRACT_EXAMPLES, deadline=None,
          suppress_health_check=list(HealthCheck))
def test_contract(case):
    response = case.call_and_validate()
    STATUSES[case.operation.label][response.status_code] += 1


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    for label, counts in sorted(STATUSES.items()):
        print(f"\n{label}: {sum(counts.values())} calls, statuses {dict(sorted(counts.items()))}")


# Random strings are almost never installed backend names, so the run above mostly exercises
# the 422 paths. This second run maps every generated backend name onto an installed one
# (only strings: a negative case that put a number there stays negative), so schema-valid
# requests reach the solvers and their responses are checked against the spec too.
solver_schema = schemathesis.openapi.from_asgi(
    "/openapi.json", make_contract_app(), config=CONFIG
).include(method="POST")
INSTALLED = available_backends()


def _installed(name):
    if not isinstance(name, str):
        return name
    return INSTALLED[zlib.crc32(name.encode("utf-8", "surrogatepass")) % len(INSTALLED)]


@solver_schema.hook("map_body")
def _installed_backends(context, body):
    for part in (body, body.get("plan") if isinstance(body, dict) else None,
                 body.get("allocation") if isinstance(body, dict) else None):
        if isinstance(part, dict) and "backend" in part:
            part["backend"] = _installed(part["backend"])
    if isinstance(body, dict):
        if "reference" in body:
            body["reference"] = _installed(body["reference"])
        if isinstance(body.get("backends"), list):
            body["backends"] = [_installed(b) for b in body["backends"]]
    return body


@solver_schema.parametrize()
@settings(max_examples=CONTRACT_EXAMPLES, deadline=None,
          suppress_health_check=list(HealthCheck))
def test_contract_installed_backends(case):
    response = case.call_and_validate()
    STATUSES["installed backends: " + case.operation.label][response.status_code] += 1

