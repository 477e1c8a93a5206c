"""Contract tests: schemathesis drives every operation from the served OpenAPI document.

Every built-in check (``--checks all``: no server error, status codes, content
types, headers and bodies conform to the spec, schema-valid data accepted,
schema-invalid data rejected, unsupported methods, ...), three fixed seeds and
a bounded number of examples per operation (few in the suite, 200 in ``make
contract``).

One check is configured, not disabled: ``positive_data_acceptance`` also
accepts 413 and 422 for schema-valid data, for what JSON Schema cannot say:
strictly increasing sample times, per-sample lists as long as the trajectory,
installed backend names, coincident contact points, a zero normal, and the
limits that are products (duration x rate samples; samples x backend cost).
Everything the schema can say (sizes, ranges, ``oneOf`` 2D/3D allocations,
plan-or-allocation comparisons, the sample, contact and backend caps of the
server) it says, and the server enforces exactly that.
"""

from __future__ import annotations

import zlib
from collections import Counter, defaultdict

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import CHECKS, load_all_checks
from schemathesis.config import SchemathesisConfig
from tests_service_helpers import (
    CONTRACT_EXAMPLES,
    CONTRACT_FULL,
    CONTRACT_SEEDS,
    make_contract_app,
)

from planner.models import MAX_BACKEND_NAME
from service.app import shut_down, warm_up

pytestmark = pytest.mark.xdist_group("service-contract")  # one app per module

load_all_checks()
ALL_CHECKS = CHECKS.get_all()
APP = make_contract_app(start=False)  # the schema is read now; pools start at the first case
INSTALLED: list[str] = []
STATUSES: dict[str, Counter] = defaultdict(Counter)


def _config(seed: int, coverage: bool) -> SchemathesisConfig:
    return SchemathesisConfig.from_str(f"""
seed = {seed}

[generation]
max-examples = {CONTRACT_EXAMPLES}

[phases.coverage]
enabled = {str(coverage).lower()}

[checks.positive_data_acceptance]
expected-statuses = ["2xx", "413", "422"]
""")


def _ready() -> None:
    """Start the pools (blocking, once; a no-op when up) and record the installed backends.

    Every xdist worker imports this module; only the one that runs it starts its pools.
    """
    warm_up(APP)
    INSTALLED[:] = APP.state.backend_names


def _installed(name):
    if not isinstance(name, str) or len(name) > MAX_BACKEND_NAME:  # negative data stays so
        return name
    _ready()
    return INSTALLED[zlib.crc32(name.encode("utf-8", "surrogatepass")) % len(INSTALLED)]


def _installed_backends(context, body):
    """Map generated backend names onto installed ones, so valid requests reach the solvers."""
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


def _make_test(seed: int, installed: bool, coverage: bool, method: str | None = None):
    schema = schemathesis.openapi.from_asgi("/openapi.json", APP, config=_config(seed, coverage))
    if method is not None:
        schema = schema.include(method=method)
    if installed:
        # Random strings are almost never installed backend names, so the plain run mostly
        # exercises the 422 paths; this one maps every generated name (only strings of a
        # valid length: a negative case that put a number or a long string there stays so) onto an installed one.
        schema = schema.include(method="POST")
        schema.hook("map_body")(_installed_backends)
    label = (f"seed {seed}{' installed backends' if installed else ''}"
             f"{' coverage' if coverage else ''}: ")

    @schema.parametrize()
    @settings(max_examples=CONTRACT_EXAMPLES, deadline=None,
              suppress_health_check=list(HealthCheck))
    def test(case):
        _ready()
        response = case.call_and_validate(checks=ALL_CHECKS)
        STATUSES[label + case.operation.label][response.status_code] += 1

    return test


# The coverage phase (every boundary and negative variant of every field, ~1000 calls per
# operation whatever the example count, the same variants for any seed) runs for every
# seed and both variants in `make contract`. In the suite it runs once per operation, on
# the first seed: the POST operations in the installed-backends variant (whose variants
# reach the solvers), the GET ones in a test of their own.
for _seed in CONTRACT_SEEDS:
    globals()[f"test_contract_seed{_seed}"] = _make_test(_seed, installed=False,
                                                         coverage=CONTRACT_FULL)
    globals()[f"test_contract_installed_backends_seed{_seed}"] = _make_test(
        _seed, installed=True, coverage=CONTRACT_FULL or _seed == CONTRACT_SEEDS[0])
if not CONTRACT_FULL:
    test_contract_coverage_of_get_operations = _make_test(
        CONTRACT_SEEDS[0], installed=False, coverage=True, method="GET")


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    for label, counts in sorted(STATUSES.items()):
        print(f"\n{label}: {sum(counts.values())} calls, statuses {dict(sorted(counts.items()))}")
    shut_down(APP)
