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
from schemathesis.python import asgi
from tests_service_helpers import (
    CONTRACT_EXAMPLES,
    CONTRACT_FULL,
    CONTRACT_SEEDS,
    make_contract_app,
)

from planner.models import MAX_BACKEND_NAME
from service.app import shut_down, warm_up

pytestmark = pytest.mark.xdist_group("service-pools")  # one worker, one forkserver for the pools

load_all_checks()
ALL_CHECKS = CHECKS.get_all()
APP = make_contract_app(start=False)  # the schema is read now; pools start at the first case
INSTALLED: list[str] = []
STATUSES: dict[str, Counter] = defaultdict(Counter)
CLIENT: list[asgi.ASGIClient] = []


def _config(seed: int, coverage: bool, others: bool = True) -> SchemathesisConfig:
    """Seed, example count and phases: ``others`` are the examples and fuzzing phases."""
    return SchemathesisConfig.from_str(f"""
seed = {seed}

[generation]
max-examples = {CONTRACT_EXAMPLES}

[phases.coverage]
enabled = {str(coverage).lower()}

[phases.examples]
enabled = {str(others).lower()}

[phases.fuzzing]
enabled = {str(others).lower()}

[checks.positive_data_acceptance]
expected-statuses = ["2xx", "413", "422"]
""")


def _ready() -> None:
    """Start the pools (blocking, once; a no-op when up) and record the installed backends.

    Every xdist worker imports this module; only the one that runs it starts its pools.
    """
    warm_up(APP)
    INSTALLED[:] = APP.state.backend_names


def _client() -> asgi.ASGIClient:
    """One schemathesis ASGI client (a ``requests`` session) for every case of the module.

    Without it, schemathesis builds a client per call; and ``trust_env = False`` skips
    requests' proxy look-up in the environment, which cost more than the app's own
    validation of a rejected body (the calls never leave this process).
    """
    if not CLIENT:
        client = asgi.get_client(APP)
        client.trust_env = False
        CLIENT.append(client.__enter__())
    return CLIENT[0]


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


def _schema(seed: int, installed: bool, coverage: bool, method: str | None = None,
            others: bool = True):
    schema = schemathesis.openapi.from_asgi("/openapi.json", APP,
                                            config=_config(seed, coverage, others))
    if method is not None:
        schema = schema.include(method=method)
    if installed:
        # Random strings are almost never installed backend names, so the plain run mostly
        # exercises the 422 paths; this one maps every generated name (only strings of a
        # valid length: a negative case that put a number or a long string there stays so) onto an installed one.
        schema = schema.include(method="POST")
        schema.hook("map_body")(_installed_backends)
    return schema


def _label(seed: int, installed: bool, coverage: bool) -> str:
    return (f"seed {seed}{' installed backends' if installed else ''}"
            f"{' coverage' if coverage else ''}: ")


def _check(label: str):
    @settings(max_examples=CONTRACT_EXAMPLES, deadline=None,
              suppress_health_check=list(HealthCheck))
    def test(case):
        _ready()
        response = case.call_and_validate(checks=ALL_CHECKS, session=_client())
        STATUSES[label + case.operation.label][response.status_code] += 1

    return test


def _make_test(seed: int, installed: bool, coverage: bool):
    """One pytest test per operation, its cases built when pytest collects it."""
    return _schema(seed, installed, coverage).parametrize()(
        _check(_label(seed, installed, coverage)))


def _make_coverage_test(seed: int, installed: bool, method: str | None = None,
                        exclude_path: str | None = None):
    """The coverage phase, per operation, with its cases built when the test *runs*.

    Building them (every boundary and negative variant of every field) costs seconds,
    and every xdist worker collects every test: built at collection, as
    ``schema.parametrize()`` does, that cost is paid by each worker, not just by the
    one that runs the test. The cases, checks and hooks are the same: the test is
    built by schemathesis's own pytest builder, the one ``parametrize()`` calls.
    """
    from schemathesis.generation.feedback import FeedbackSources
    from schemathesis.pytest._test_builder import build_operation_test
    from schemathesis.python._constants.orchestrator import make_constants_value_source

    schema = _schema(seed, installed, coverage=True, method=method, others=False)
    if exclude_path is not None:
        schema = schema.exclude(path=exclude_path)
    operations = {op.label: op for op in (r.ok() for r in schema.get_all_operations())}
    check = _check(_label(seed, installed, True))

    @pytest.mark.parametrize("operation", sorted(operations))
    def test(operation):
        feedback = FeedbackSources(constants_value_source=make_constants_value_source(schema))
        build_operation_test(config=schema.config, operation=operations[operation],
                             test_func=check, given_kwargs={}, feedback=feedback)()

    return test


# The coverage phase (every boundary and negative variant of every field, ~1000 calls per
# operation whatever the example count, the same variants for any seed) runs for every
# seed, both variants and every operation in `make contract`. In the suite it runs once
# per operation, on the first seed: POST /v1/plans and /v1/allocations in the
# installed-backends variant (whose variants reach the solvers), the GET operations in a
# test of their own. POST /v1/comparisons is left to `make contract`: its ~2600 variants
# (a third of the suite's contract CPU) are mostly those of the plan and allocation bodies
# it nests, which the two operations above meet field by field through the same models;
# its own fields (backends, reference, plan-or-allocation) are fuzzed on every seed here.
for _seed in CONTRACT_SEEDS:
    globals()[f"test_contract_seed{_seed}"] = _make_test(_seed, installed=False,
                                                         coverage=CONTRACT_FULL)
    globals()[f"test_contract_installed_backends_seed{_seed}"] = _make_test(
        _seed, installed=True, coverage=CONTRACT_FULL)
if not CONTRACT_FULL:
    test_contract_coverage_of_post_operations_installed_backends = _make_coverage_test(
        CONTRACT_SEEDS[0], installed=True, exclude_path="/v1/comparisons")
    test_contract_coverage_of_get_operations = _make_coverage_test(
        CONTRACT_SEEDS[0], installed=False, method="GET")


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    for label, counts in sorted(STATUSES.items()):
        print(f"\n{label}: {sum(counts.values())} calls, statuses {dict(sorted(counts.items()))}")
    if CLIENT:
        CLIENT.pop().__exit__(None, None, None)
    shut_down(APP)
