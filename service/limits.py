"""Request checks the service makes before solving: size limits and installed backends."""

from __future__ import annotations

from planner.backends import available_backends
from planner.models import PlanRequest
from service.errors import ServiceError
from service.settings import Settings


def check_samples(req: PlanRequest, settings: Settings, field: str = "trajectory") -> None:
    """413 ``too_many_samples`` if the trajectory has more samples than the limit."""
    n = req.trajectory.sample_count()
    if n > settings.max_samples:
        raise ServiceError(
            413, "too_many_samples",
            f"{field}: has {n} samples, over the limit of {settings.max_samples} "
            "(ROLLING_CONTACTS_MAX_SAMPLES)", field,
        )


def check_backend(name: str, field: str = "backend") -> None:
    """422 ``unknown_backend`` naming the installed backends, before any work is done."""
    installed = available_backends()
    if name not in installed:
        raise ServiceError(
            422, "unknown_backend",
            f"{field}: unknown or uninstalled backend {name!r}; installed: {', '.join(installed)}",
            field,
        )
