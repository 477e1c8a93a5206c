"""Errors of :mod:`controller`: every bad input is a :class:`planner.errors.PlannerError`.

The project has one error taxonomy. Bad scenarios and plans the arms cannot
follow are :class:`planner.errors.ProblemError` subclasses (a boundary such as
the CLI maps them to exit status 2 with one line); a controller that cannot
go on (a singular decoupling matrix) is a :class:`ControllerError`.
"""

from __future__ import annotations

from planner.errors import PlannerError, ProblemError


class ControllerError(PlannerError):
    """Base class of the controller's run-time failures."""


class ScenarioError(ProblemError):
    """A scenario (file, dict or CLI flags) is malformed: names the field and the problem."""


class PlanRefused(ProblemError):
    """The plan cannot be simulated: it is infeasible or the arms cannot realise it."""


class ReachError(ControllerError, ValueError):
    """A task-space point is out of reach of the arms (the inverse kinematics fails)."""


class DecouplingError(ControllerError):
    """The decoupling matrix Phi of Eq. (25) is singular or ill-conditioned."""

    def __init__(self, condition: float, limit: float, t: float | None = None):
        self.condition = condition
        self.limit = limit
        self.t = t
        at = "" if t is None else f" at t = {t:.3f} s"
        super().__init__(f"decoupling matrix Phi of Eq. (25) is ill-conditioned{at}: "
                         f"cond = {condition:.3g} > {limit:.3g}")


def field_path(loc) -> str:
    """Dotted path of a pydantic error location, without pydantic's union-branch labels."""
    def branch_tag(p):
        return isinstance(p, str) and ("constrained" in p or p.startswith(("list[", "function-")))

    return ".".join(str(p) for p in loc if not branch_tag(p))
