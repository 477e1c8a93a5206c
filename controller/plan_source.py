"""Where the controller gets its plans: one interface, two implementations.

``PlanSource.get_plan(request) -> planner.models.Plan``. The controller imports
the planner for its types (and, in process, its ``plan`` function) only; the
HTTP source talks to the service (``POST {url}/v1/plans``) with the same JSON.
"""

from __future__ import annotations

from typing import Any, Protocol, Self
from zipfile import BadZipFile

import numpy as np

from planner.errors import PlannerError


class PlanSourceError(PlannerError):
    """A plan could not be obtained (planner error, HTTP error, bad response)."""


class PlanSource(Protocol):
    def get_plan(self, request: dict[str, Any]) -> Any:  # -> planner.models.Plan
        ...


class InProcessPlanSource:
    """Calls ``planner.plan(request)`` in this process (the default).

    The planner's errors (:class:`planner.errors.PlannerError`) pass through; anything
    else is a bug and surfaces as one.
    """

    def get_plan(self, request: dict[str, Any]):
        try:
            from planner import plan
        except ImportError as exc:  # pragma: no cover - the planner is part of the project
            raise PlanSourceError(f"the planner is not importable: {exc}") from exc
        return plan(request)  # bad input raises the planner's own ProblemError


class HttpPlanSource:
    """POSTs the request to ``{url}/v1/plans`` and parses the reply into ``planner.models.Plan``.

    Parameters
    ----------
    url : str
        The service's base URL, e.g. ``http://127.0.0.1:8000``.
    timeout : float
        Seconds to wait for each reply.
    client : httpx.Client, optional
        Your own client (its transport, proxies, auth); the source then never closes it.
        Without one, the source makes one on first use and reuses it, so consecutive plans
        share the keep-alive connection and one TLS context. Use the source as a context
        manager, or call :meth:`close`, to close it.
    fmt : {"npz", "arrow", "json"}
        The plan format asked for with ``Accept``. The binary ones carry the float64 columns
        as they are (the same values as JSON, which round-trips doubles exactly) and are much
        cheaper to decode: the paper's 8001-sample plan over loopback takes about 6x less wall
        time and 12x less client CPU as npz than as gzipped JSON (``bench_service --scenario
        plan_source``). They are asked for without compression (``Accept-Encoding:
        identity``): float64 columns barely compress, so gzip only costs CPU at both ends. The
        reply is decoded by its ``Content-Type``, so a server that answers JSON still works.
    """

    def __init__(self, url: str, timeout: float = 120.0, client=None, fmt: str = "npz"):
        from planner.encoding import MEDIA_TYPES

        if fmt not in MEDIA_TYPES:
            raise PlanSourceError(f"fmt: {fmt!r} is not one of {', '.join(MEDIA_TYPES)}")
        self.url = url.rstrip("/")
        self.timeout = timeout
        self.client = client
        self.fmt = fmt
        self._headers = {"Accept": MEDIA_TYPES[fmt]}
        if fmt != "json":
            self._headers["Accept-Encoding"] = "identity"
        self._own = None  # the client this source made, on first use

    def _client(self):
        if self.client is not None:
            return self.client
        if self._own is None:
            import httpx

            self._own = httpx.Client(timeout=self.timeout)
        return self._own

    def close(self) -> None:
        """Close the HTTP client this source made (never one passed in)."""
        if self._own is not None:
            self._own.close()
            self._own = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def get_plan(self, request: dict[str, Any]):
        import httpx
        from pydantic import ValidationError

        from planner.encoding import MEDIA_TYPES, decode_plan
        from planner.models import Plan

        try:
            r = self._client().post(f"{self.url}/v1/plans", json=request, timeout=self.timeout,
                                    headers=self._headers)
        except httpx.HTTPError as exc:
            raise PlanSourceError(f"POST {self.url}/v1/plans failed: {exc}") from exc
        if r.status_code != 200:
            raise PlanSourceError(f"POST {self.url}/v1/plans: HTTP {r.status_code}: {r.text[:500]}")
        media = r.headers.get("content-type", "").split(";")[0].strip().lower()
        binary = {v: k for k, v in MEDIA_TYPES.items() if k != "json"}
        if media in binary:
            try:
                return decode_plan(r.content, binary[media])
            except (ValueError, KeyError, EOFError, OSError, BadZipFile) as exc:  # corrupt bytes
                raise PlanSourceError(f"reply is not a {binary[media]} plan: {exc}") from exc
        try:
            body = r.json()
        except ValueError as exc:
            raise PlanSourceError(f"reply is not JSON: {exc}") from exc
        if isinstance(body, dict) and "plan" in body and "t" not in body:
            body = body["plan"]
        try:
            return Plan.model_validate(body)
        except ValidationError as exc:
            raise PlanSourceError(f"reply is not a Plan: {exc}") from exc


FIELDS_N = ("t", "phi1", "phi2", "phi1_dot", "phi2_dot", "phi1_ddot", "phi2_ddot", "f_cc",
            "f_cc_desired", "friction_angle1", "friction_angle2", "reach_margin1",
            "reach_margin2", "link_clearance1", "link_clearance2")
FIELDS_2 = ("contact1", "contact2", "e12", "f1", "f2", "resultant_force")
FIELDS_3 = ("pose", "pose_dot", "pose_ddot", "pose_dddot", "external_wrench", "theta1",
            "theta2", "theta1_dot", "theta2_dot", "tau1", "tau2")


def plan_arrays(plan) -> dict[str, np.ndarray]:
    """The plan's columns as numpy arrays (works on a Plan or any object/dict with them)."""
    get = (lambda k: plan[k]) if isinstance(plan, dict) else (lambda k: getattr(plan, k))
    out = {}
    for k in FIELDS_N + FIELDS_2 + FIELDS_3:
        try:
            out[k] = np.asarray(get(k), dtype=float)
        except (KeyError, AttributeError):
            if k in ("t", "pose", "phi1", "phi2"):
                raise PlanSourceError(f"plan has no field {k!r}") from None
    return out
