"""Do all backends agree on feasibility? A seeded sweep of random 2D and 3D allocations.

Each problem's verdict is known by construction, not by asking a solver:

* **feasible**: forces f_k are drawn strictly inside the friction cones, at most
  0.9 of mu from the normal (inside the inscribed 8-facet pyramid too, whose
  worst-case radius is cos(pi/8) mu = 0.924 mu); the load is their resultant force
  and moment (Eqs. (29)-(30)), so those forces certify feasibility.
* **infeasible**: every cone (Eqs. (15)-(16)) lies strictly inside the half-space
  u . f > 0 of a random direction u (angle(n_k, u) + atan(mu_k) < pi/2), while the
  load asks u . f_r < 0; no sum of forces in the cones can supply it (a separating
  hyperplane certifies it). A tenth of the infeasible problems are instead two
  spatial contacts asked for a moment about the line through them, which point
  contacts cannot make.

Each backend solves every problem with its default settings; a verdict agrees if
it is feasible (optimal or inaccurate, balance and cone rows met to 1e-6 relative to
the load) for a feasible problem, or infeasible (``infeasible`` or
``infeasible_inaccurate``) for an infeasible one. ``python -m bench.bench_agreement``
prints the backend x verdict table for 200 + 200 problems.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

from planner.backends import available_backends, get_backend
from planner.errors import PlannerError
from planner.force_problem import ForceProblem, build_problem, residuals
from planner.status import Status

FEASIBLE_FRACTION = 0.9  # |f_t| <= 0.9 mu f_n for the certifying forces
AGREE_TOL = 1e-6  # relative residual of a "feasible" answer


@dataclass
class Case:
    """One random allocation and its verdict by construction."""

    points: np.ndarray  # (1, l, d) [m]
    normals: np.ndarray  # (1, l, d)
    mu: np.ndarray  # (l,)
    force: np.ndarray  # (1, d) [N]
    moment: np.ndarray  # (1, 1 | 3) [N m]
    min_normal_force: float  # [N]
    feasible: bool
    seed: int

    @property
    def dim(self) -> int:
        """Dimension d."""
        return self.points.shape[2]

    @property
    def contacts(self) -> int:
        """Contact count l."""
        return self.points.shape[1]

    def problem(self, cone: str) -> ForceProblem:
        """The allocation problem with exact cones or the 8-facet pyramid."""
        return build_problem(self.points, self.normals, self.mu, self.force, self.moment,
                             min_normal_force=self.min_normal_force, cone=cone)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _tangent_perturbation(rng: np.random.Generator, n: np.ndarray) -> np.ndarray:
    """A random unit vector perpendicular to each row of n."""
    v = rng.normal(size=n.shape)
    v -= np.einsum("kd,kd->k", v, n)[:, None] * n
    return _unit(v)


def random_case(seed: int, feasible: bool) -> Case:
    """Draw one problem of 2-8 contacts in 2D or 3D with a known verdict (module docstring)."""
    rng = np.random.default_rng(seed)
    d = int(rng.choice([2, 3]))
    l = int(rng.integers(2, 9))
    mu = rng.uniform(0.2, 1.0, l)
    radius = rng.uniform(0.05, 0.3)
    if feasible:
        # Contacts anywhere on a sphere (circle), normals inward, tilted within the cone.
        p_dir = _unit(rng.normal(size=(l, d)))
        normals = _unit(-p_dir + 0.3 * rng.normal(size=(l, d)))
        points = radius * p_dir
        fn = rng.uniform(1.0, 20.0, l) * 10.0 ** rng.uniform(-1.0, 2.0)  # 0.1 N to 2 kN
        ratio = FEASIBLE_FRACTION * rng.uniform(0.0, 1.0, l) * mu
        t = _tangent_perturbation(rng, normals)
        forces = fn[:, None] * normals + (ratio * fn)[:, None] * t  # inside every cone
        force = forces.sum(axis=0)
        if d == 2:
            moment = np.array([np.sum(points[:, 0] * forces[:, 1] - points[:, 1] * forces[:, 0])])
        else:
            moment = np.cross(points, forces).sum(axis=0)
        fmin = float(rng.choice([0.0, 0.5 * fn.min()]))
        return Case(points[None], normals[None], mu, force[None], moment[None], fmin, True, seed)
    if d == 3 and l == 2 and rng.uniform() < 0.5:
        # Two spatial contacts: a moment about the line through them is out of reach.
        points = radius * np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
        normals = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
        force = rng.normal(size=3)
        moment = np.array([rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 1.0), 0.0, 0.0])
        return Case(points[None], normals[None], mu, force[None], moment[None], 0.0, False, seed)
    # Every cone inside the half-space u . f > 0: angle(n_k, u) < pi/2 - atan(mu_k).
    u = _unit(rng.normal(size=d))
    spare = np.pi / 2 - np.arctan(mu)
    tilt = rng.uniform(0.0, 0.9, l) * spare
    side = _tangent_perturbation(rng, np.broadcast_to(u, (l, d)).copy())
    normals = np.cos(tilt)[:, None] * u + np.sin(tilt)[:, None] * side
    points = radius * _unit(rng.normal(size=(l, d)))
    force = _unit(rng.normal(size=d))
    force -= (force @ u + rng.uniform(0.05, 1.0)) * u  # u . f_r < 0
    force *= rng.uniform(1.0, 20.0) * 10.0 ** rng.uniform(-1.0, 2.0)
    moment = rng.normal(size=1 if d == 2 else 3) * 0.1
    fmin = float(rng.choice([0.0, 1.0]))
    return Case(points[None], normals[None], mu, force[None], moment[None], fmin, False, seed)


def cases(n_feasible: int, n_infeasible: int, seed: int = 0) -> list[Case]:
    """The seeded set: problem i is drawn from seed (seed, i)."""
    out = [random_case(seed * 100_003 + i, True) for i in range(n_feasible)]
    out += [random_case(seed * 100_003 + 50_000 + i, False) for i in range(n_infeasible)]
    return out


def verdict(case: Case, backend: str) -> tuple[bool | None, str]:
    """The backend's verdict: True feasible, False infeasible, None neither; and its status."""
    be = get_backend(backend)
    cone = "exact" if (case.dim == 2 or be.capabilities.socp) else "pyramid"
    prob = case.problem(cone)
    try:
        sol = be.solve(prob)
    except PlannerError as exc:
        return None, f"error: {exc}"
    st = Status(sol.status[0])
    if st.is_infeasible:
        return False, st.value
    x = sol.x[0]
    if st in (Status.optimal, Status.inaccurate) and np.all(np.isfinite(x)):
        bal, viol = residuals(prob, x[None])
        scale = 1.0 + np.abs(prob.b).max() + np.abs(prob.h).max(initial=0.0)
        if bal[0] <= AGREE_TOL * scale and viol[0] <= AGREE_TOL * scale:
            return True, st.value
        return None, f"{st.value} with residuals {bal[0]:.2g}, {viol[0]:.2g}"
    return None, st.value


def solvable(case: Case, backend: str) -> bool:
    """Whether the backend takes this kind of problem (closed form: planar pairs only)."""
    return get_backend(backend).supports(case.dim, case.contacts) is None


def agreement_table(case_list: list[Case], backends: list[str], progress: bool = False
                    ) -> tuple[dict[str, dict[str, list[int]]], list[tuple[str, int, bool, str]]]:
    """Count, per backend and true verdict, agreements and disagreements; list the latter."""
    table: dict[str, dict[str, list[int]]] = {}
    wrong: list[tuple[str, int, bool, str]] = []
    for name in backends:
        row = {"feasible": [0, 0], "infeasible": [0, 0]}
        for case in case_list:
            if not solvable(case, name):
                continue
            got, status = verdict(case, name)
            key = "feasible" if case.feasible else "infeasible"
            if got is case.feasible:
                row[key][0] += 1
            else:
                row[key][1] += 1
                wrong.append((name, case.seed, case.feasible, status))
        table[name] = row
        if progress:
            print(f"  {name}: {row}", flush=True)
    return table, wrong


def format_table(table: dict[str, dict[str, list[int]]]) -> str:
    """Markdown table: backend | feasible agree | disagree | infeasible agree | disagree."""
    lines = ["| backend | feasible: agree | disagree | infeasible: agree | disagree |",
             "|---|---:|---:|---:|---:|"]
    for name, row in table.items():
        lines.append(f"| {name} | {row['feasible'][0]} | {row['feasible'][1]} | "
                     f"{row['infeasible'][0]} | {row['infeasible'][1]} |")
    return "\n".join(lines)


def main() -> None:
    """Run the sweep and print the table and every disagreement."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--feasible", type=int, default=200)
    ap.add_argument("--infeasible", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backends", nargs="*", default=None)
    args = ap.parse_args()
    case_list = cases(args.feasible, args.infeasible, args.seed)
    dims = {(c.dim, c.feasible) for c in case_list}
    t0 = time.perf_counter()
    table, wrong = agreement_table(case_list, args.backends or available_backends(), True)
    print(f"{len(case_list)} problems ({sorted(dims)}), {time.perf_counter() - t0:.1f} s")
    print(format_table(table))
    for name, seed, feas, status in wrong:
        print(f"DISAGREE {name} seed={seed} feasible={feas}: {status}")


if __name__ == "__main__":
    main()
