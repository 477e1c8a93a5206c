"""Request examples shown in the OpenAPI (and tried first by the contract tests)."""

from __future__ import annotations

from planner.paper import paper_request

PAPER_PLAN = paper_request()

SHORT_PLAN = {
    **PAPER_PLAN,
    "trajectory": {**PAPER_PLAN["trajectory"], "duration": 0.5, "rate": 100.0},
}

PLAN_EXAMPLES = {
    "paper": {
        "summary": "The paper's simulation (Eq. (35), 8 s at 1 kHz), examples/paper.json",
        "value": PAPER_PLAN,
    },
    "short": {"summary": "Its first 0.5 s at 100 Hz", "value": SHORT_PLAN},
}

HOLD = {
    "contacts": [
        {"point": [-0.11, 0.0], "normal": [1.0, 0.0], "friction_coefficient": 0.5},
        {"point": [0.11, 0.0], "normal": [-1.0, 0.0], "friction_coefficient": 0.5},
    ],
    "force": [0.0, 4.2183],
    "moment": 0.0,
    "critical_force": 10.0,
    "backend": "closed-form",
}

ALLOCATION_EXAMPLES = {
    "hold": {"summary": "Hold the paper's ball (0.43 kg) between two flat palms, f_cc^d = 10 N",
             "value": HOLD},
    "infeasible": {
        "summary": "Palms that can only push where a pull is needed (200 OK, status "
                   "infeasible, with the binding contact and constraint in the diagnosis)",
        "value": {"contacts": [{"point": [-0.11, 0.0], "normal": [1.0, 0.0]},
                               {"point": [0.0, -0.11], "normal": [0.0, 1.0]}],
                  "force": [-5.0, 0.0], "backend": "closed-form"},
    },
}

COMPARISON_EXAMPLES = {
    "allocation": {"summary": "The holding allocation on two backends",
                   "value": {"allocation": HOLD, "backends": ["closed-form", "cvxpy:CLARABEL"],
                             "reference": "closed-form"}},
    "plan": {"summary": "The short plan on two backends",
             "value": {"plan": SHORT_PLAN, "backends": ["closed-form", "batched:osqp"],
                       "reference": "closed-form"}},
}
