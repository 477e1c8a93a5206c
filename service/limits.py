"""Admission control: what the service checks before any solve, in the server process.

Every check here is cheap (no solver is imported) and answers 413 naming the
limit and its setting, or 422 for a backend that is not installed:

- trajectory samples at most ``max_samples`` (``too_many_samples``);
- contacts of an allocation at most ``max_contacts`` (``too_many_contacts``);
- backends of a comparison at most ``max_comparison_backends`` (``too_many_backends``);
- estimated work at most ``max_cost`` (``too_costly``).

The estimated work of a request is its number of force problems (the
trajectory samples; 1 for an allocation, scaled by its contacts) times the
per-problem cost of each backend it runs, from :data:`BACKEND_COST_US`:
microseconds per sample measured on the paper's planar problem (2 cores,
``bench/bench_service.py`` prints the measured table), rounded up. It also
picks the request's cost class (:func:`cost_class`): ``small`` up to
``small_cost``, else ``large``.
"""

from __future__ import annotations

from collections.abc import Sequence

from planner.models import AllocationRequest, ComparisonRequest, PlanRequest
from service.errors import ServiceError, clip
from service.settings import Settings

# Per-sample cost [us] by backend family (name up to the colon); measured per sample of a
# 101-sample plan: closed-form 14, batched 69-81, qpsolvers 98-2177, cvxpy 1306-2997.
BACKEND_COST_US = {"closed-form": 20.0, "batched": 100.0, "qpsolvers": 2500.0, "cvxpy": 3000.0}
UNKNOWN_BACKEND_COST_US = 3000.0


def backend_cost(name: str) -> float:
    """Estimated cost of one force problem on backend ``name`` [us]."""
    return BACKEND_COST_US.get(name.split(":", 1)[0], UNKNOWN_BACKEND_COST_US)


def check_samples(req: PlanRequest, settings: Settings, field: str = "trajectory") -> int:
    """413 ``too_many_samples`` if the trajectory has more samples than the limit; the count."""
    n = req.trajectory.sample_count()
    if n > settings.max_samples:
        raise ServiceError(
            413, "too_many_samples",
            f"{field}: has {n} samples, over the limit of {settings.max_samples} "
            "(ROLLING_CONTACTS_MAX_SAMPLES)", field,
        )
    return n


def check_contacts(req: AllocationRequest, settings: Settings,
                   field: str = "contacts") -> int:
    """413 ``too_many_contacts`` over ``max_contacts``; the count."""
    n = len(req.contacts)
    if n > settings.max_contacts:
        raise ServiceError(
            413, "too_many_contacts",
            f"{field}: has {n} contacts, over the limit of {settings.max_contacts} "
            "(ROLLING_CONTACTS_MAX_CONTACTS)", field,
        )
    return n


def check_backend(name: str, installed: Sequence[str], field: str = "backend") -> None:
    """422 ``unknown_backend`` naming the installed backends, before any work is done."""
    if name not in installed:
        raise ServiceError(
            422, "unknown_backend",
            f"{field}: unknown or uninstalled backend {clip(name)!r}; installed: {', '.join(installed)}",
            field,
        )


def check_cost(problems: float, backends: Sequence[str], settings: Settings,
               field: str) -> float:
    """413 ``too_costly`` if ``problems`` x the backends' costs is over ``max_cost``; the cost."""
    cost = problems * sum(backend_cost(b) for b in backends)
    if cost > settings.max_cost:
        raise ServiceError(
            413, "too_costly",
            f"{field}: the estimated work, {problems:g} force problems on "
            f"{', '.join(backends)}, is {cost / 1e6:.3g} s, over the limit of "
            f"{settings.max_cost / 1e6:.3g} s (ROLLING_CONTACTS_MAX_COST, in us); "
            "use fewer samples or faster backends (GET /v1/backends)", field,
        )
    return cost


def cost_class(cost: float, settings: Settings) -> str:
    """``small`` or ``large``: the pool a request of estimated ``cost`` [us] runs in."""
    return "small" if cost <= settings.small_cost else "large"


def admit_plan(req: PlanRequest, settings: Settings, installed: Sequence[str]) -> str:
    """Check a plan request; its cost class."""
    n = check_samples(req, settings)
    check_backend(req.backend, installed)
    return cost_class(check_cost(n, [req.backend], settings, "trajectory"), settings)


def admit_allocation(req: AllocationRequest, settings: Settings,
                     installed: Sequence[str]) -> str:
    """Check an allocation request; its cost class."""
    n = check_contacts(req, settings)
    check_backend(req.backend, installed)
    return cost_class(check_cost(n / 2, [req.backend], settings, "contacts"), settings)


def admit_comparison(req: ComparisonRequest, settings: Settings,
                     installed: Sequence[str]) -> str:
    """Check a comparison request; its cost class."""
    names = list(req.backends) if req.backends else list(installed)
    if len(names) > settings.max_comparison_backends:
        field = "backends" if req.backends else "backends (default: every installed one)"
        raise ServiceError(
            413, "too_many_backends",
            f"{field}: {len(names)} backends, over the limit of "
            f"{settings.max_comparison_backends} (ROLLING_CONTACTS_MAX_COMPARISON_BACKENDS)",
            "backends",
        )
    reference = req.reference
    assert reference is not None  # ComparisonRequest._one fills the default reference
    check_backend(reference, installed, "reference")
    for k, name in enumerate(req.backends or []):
        check_backend(name, installed, f"backends.{k}")
    run = names if reference in names else [*names, reference]
    cost: float
    if req.plan is not None:
        n = check_samples(req.plan, settings, "plan.trajectory")
        check_cost(n, run, settings, "plan.trajectory" if req.backends else "backends")
        cost = n * sum(backend_cost(b) for b in run)
    else:
        assert req.allocation is not None  # the model's validator: exactly one of the two
        k = check_contacts(req.allocation, settings, "allocation.contacts")
        cost = check_cost(k / 2, run, settings, "allocation.contacts")
    return cost_class(cost, settings)
