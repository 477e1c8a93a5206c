"""Domain statuses of the planner: plain enums, no pydantic.

Every backend maps its solver's native statuses to :class:`Status` through its
own ``STATUS_MAP``; a plan reports one :class:`SampleStatus` per sample. The
pydantic models of :mod:`planner.models` use these types and re-export them.
"""

from __future__ import annotations

from collections.abc import Iterable
from enum import Enum

STATUS_DTYPE = "<U24"  # fixed-width strings: vectorised comparisons, no Python objects


class Status(str, Enum):
    """One status type for every backend; inaccurate is never reported as optimal."""

    optimal = "optimal"
    inaccurate = "inaccurate"
    infeasible = "infeasible"
    infeasible_inaccurate = "infeasible_inaccurate"
    max_iterations = "max_iterations"
    time_limit = "time_limit"
    numerical_error = "numerical_error"
    failed = "failed"
    # the arms cannot realise the planned motion and forces (planner.reach)
    torque_limit = "torque_limit"
    joint_limit = "joint_limit"
    collision = "collision"
    unreachable = "unreachable"

    @property
    def is_infeasible(self) -> bool:
        """True for the two infeasible statuses."""
        return self in (Status.infeasible, Status.infeasible_inaccurate)

    @classmethod
    def worst(cls, statuses: Iterable[Status | str]) -> Status:
        """Return the worst of some statuses (or their string values); infeasible is last."""
        order = [cls.optimal, cls.inaccurate, cls.max_iterations, cls.time_limit,
                 cls.numerical_error, cls.failed, cls.torque_limit, cls.joint_limit,
                 cls.collision, cls.unreachable, cls.infeasible_inaccurate, cls.infeasible]
        return max((cls(s) for s in statuses), key=order.index)


class SampleStatus(str, Enum):
    """Per-sample outcome of a plan."""

    ok = "ok"
    no_exact_solution = "no_exact_solution"  # Eqs. (31)-(34) have no root; minimax contacts used
    critical_force_raised = "critical_force_raised"  # the cones need f_cc > f_cc^d
    singular = "singular"  # f_r vanishes or reverses: e12 perpendicular to f_r is undefined
    inaccurate = "inaccurate"  # the solver's answer misses its tolerance
    infeasible = "infeasible"
    solver_failed = "solver_failed"
    unreachable = "unreachable"  # a palm pose is out of its arm's reach
    collision = "collision"  # link 1 or 2 of an arm overlaps the object
    joint_limit = "joint_limit"  # a joint angle leaves robots.armN.joint_limits
    torque_limit = "torque_limit"  # a joint torque exceeds robots.armN.torque_limits
