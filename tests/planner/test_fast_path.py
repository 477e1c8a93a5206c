"""The circle's fast path in ``planner.plan`` equals the general allocation to 1e-12,
relative to the load (1 + max |f_r| [N]).

On a circle whose contact plan is exact, ``planner.plan`` on ``closed-form`` reads
the forces off the contact plan (f_i = F_i n_i, Figure 6) instead of building and
solving the general ForceProblem (:func:`planner.planning.circle_allocation`).
Here the general path is run explicitly (build the problem, solve it with the
``closed-form`` backend, assemble) and every column of the two plans is compared.
"""

import copy

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import planner
from planner.backends import get_backend
from planner.models import Plan, PlanRequest
from planner.planning import assemble, circle_allocation, prepare

TOL = 1e-12


def _general(req: PlanRequest) -> Plan:
    """The plan through the general allocation: ForceProblem + closed-form backend."""
    ctx = prepare(req)
    return assemble(ctx, get_backend("closed-form").solve(ctx.problem, req.backend_options),
                    "closed-form")


def _assert_same(fast: Plan, general: Plan) -> None:
    """Every column equal to TOL relative to the load: the two paths round differently.

    Hypothesis found a fast grasp (2 kg, period 0.5 s, f_r up to about 36 N) with f_cc^d =
    0.25 N where the fast path's f_cc was 1.35e-12 N below the general one's: 4e-14 of the
    load, which an absolute 1e-12 N could not allow for.
    """
    scale = 1.0 + float(np.abs(general.array("resultant_force")).max())  # [N]
    assert fast.status == general.status
    assert fast.solver.statuses == general.solver.statuses
    assert list(fast.sample_status) == list(general.sample_status)
    assert fast.warnings == general.warnings
    assert (fast.diagnosis is None) == (general.diagnosis is None)
    for name in Plan.model_fields:
        a, b = getattr(fast, name), getattr(general, name)
        if not isinstance(a, np.ndarray):
            continue
        if a.dtype.kind == "f":
            np.testing.assert_allclose(a, b, rtol=TOL, atol=TOL * scale, err_msg=name)
        else:
            np.testing.assert_array_equal(a, b, err_msg=name)
    for name in ("max_balance_residual", "max_cone_violation"):
        assert abs(getattr(fast.solver, name) - getattr(general.solver, name)) < TOL * scale


def test_paper_plan_takes_the_fast_path_and_equals_the_general_one(paper_request):
    req = PlanRequest.model_validate(paper_request)
    ctx = prepare(req)
    sol = circle_allocation(ctx, 1e-9, "numpy")
    assert sol is not None and sol.extras["path"] == "circle"
    fast = planner.plan(req)
    assert fast.solver.solve_time_s > 0.0  # the fast path is timed, not reported as free
    _assert_same(fast, _general(req))


def test_other_shapes_and_inexact_samples_take_the_general_path(paper_request):
    ellipse = copy.deepcopy(paper_request)
    ellipse["object"]["shape"] = {"kind": "ellipse", "semi_axes": [0.12, 0.09]}
    ellipse["object"]["inertia"] = 0.003
    ellipse["trajectory"].update(duration=0.2, rate=100.0)
    assert circle_allocation(prepare(PlanRequest.model_validate(ellipse)), 1e-9, "numpy") is None
    spinning = copy.deepcopy(paper_request)
    spinning["trajectory"].update(duration=0.2, rate=100.0)
    spinning["external_wrench"] = [0.0, 0.0, 0.05]  # m_r != 0: no root of Eqs. (31)-(34)
    req = PlanRequest.model_validate(spinning)
    assert circle_allocation(prepare(req), 1e-9, "numpy") is None
    _assert_same(planner.plan(req), _general(req))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    radius=st.floats(0.03, 0.2), mass=st.floats(0.05, 3.0), mu=st.floats(0.05, 1.5),
    fcc=st.floats(0.1, 40.0), amplitude=st.floats(0.0, 0.2), period=st.floats(0.5, 6.0),
    y=st.floats(0.2, 0.4), wx=st.floats(-3.0, 3.0), wy=st.floats(-3.0, 3.0),
    moment=st.sampled_from([0.0, 0.0, 0.02]), arms=st.booleans(),
    gravity=st.sampled_from([[0.0, -9.81], [0.0, 0.0], [1.0, -5.0]]),
)
@example(radius=0.125, mass=2.0, mu=1.0, fcc=0.25, amplitude=0.1953125, period=0.5, y=0.25,
         wx=0.0, wy=0.0, moment=0.0, arms=False, gravity=[0.0, -9.81])  # see _assert_same
def test_property_fast_path_equals_general_path(paper_request, radius, mass, mu, fcc, amplitude,
                                               period, y, wx, wy, moment, arms, gravity):
    r = copy.deepcopy(paper_request)
    r["object"] = {"shape": {"kind": "circle", "radius": radius}, "mass": mass}
    r.update(friction_coefficient=mu, critical_force=fcc, gravity=gravity,
             external_wrench=[wx, wy, moment])
    r["trajectory"].update(amplitude=amplitude, period=period, y=y, duration=0.3, rate=100.0)
    if not arms:
        r["robots"] = None
    req = PlanRequest.model_validate(r)
    _assert_same(planner.plan(req), _general(req))


@pytest.mark.parametrize("field, value", [("tolerance", 1e-6), ("cone_facets", 12)])
def test_neutral_options_keep_the_fast_path_equal(paper_request, field, value):
    r = copy.deepcopy(paper_request)
    r["trajectory"].update(duration=0.5, rate=100.0)
    r["backend_options"] = {field: value}
    req = PlanRequest.model_validate(r)
    _assert_same(planner.plan(req), _general(req))
