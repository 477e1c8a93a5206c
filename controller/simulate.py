"""Closed-loop simulation of Section 5: the public face of the simulator.

``simulate(scenario)`` runs one scenario (a :class:`Scenario`, a preset name,
a file path or a dict of scenario fields) and returns a :class:`Result`. The
parts live in their own modules: :mod:`controller.scenario` (the validated
schema and presets), :mod:`controller.reference` (the plan interpolated to the
control rate), :mod:`controller.sensors`, :mod:`controller.actuators`,
:mod:`controller.loop` (the closed loop), :mod:`controller.metrics` and
:mod:`controller.output`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from controller.errors import PlanRefused, ScenarioError
from controller.loop import (
    Observation,
    PaperController,
    Result,
    estimated_system,
    refuse,
    run,
    setup,
    true_system,
)
from controller.metrics import compute_metrics, eq45_check
from controller.output import COLUMNS, columns, write_data
from controller.plant import Plant, PlantState
from controller.scenario import (
    DEFAULT_PAPER_SQUEEZE,
    EXAMPLES,
    PAPER_REQUEST,
    Scenario,
    experiment_request,
    from_dict,
    load,
    make_scenario,
    preset,
)

__all__ = [
    "COLUMNS", "DEFAULT_PAPER_SQUEEZE", "EXAMPLES", "PAPER_REQUEST", "Observation",
    "PaperController", "PlanRefused", "Plant", "PlantState", "Result", "Scenario",
    "ScenarioError", "columns", "compute_metrics", "eq45_check", "estimated_system",
    "experiment_request", "from_dict", "load", "make_scenario", "preset", "refuse", "run",
    "setup", "simulate", "true_system", "write_data", "write_outputs",
]


def simulate(scenario: Scenario | str | Path | dict[str, Any] = "paper", *, plan_source=None,
             controller=None, progress: bool = False, **fields) -> Result:
    """Run one closed-loop simulation.

    Parameters
    ----------
    scenario: a :class:`Scenario`, ``"paper"`` / ``"experiment"``, a scenario file, or a
        dict of scenario fields (with an optional ``base``).
    plan_source: where plans come from (default: the planner in this process).
    controller: a callable ``controller(obs: Observation) -> tau`` (6,) [N m] held over
        the next period; default: the Section 3.2 feedback (:class:`PaperController`).
    fields: scenario fields to override (``duration=1.5``, ``feedforward_phi=True``).

    Raises
    ------
    ScenarioError: a bad field (names it). PlanRefused: the plan cannot be simulated.
    """
    if isinstance(scenario, Scenario):
        sc = scenario
    elif isinstance(scenario, dict):
        sc = from_dict(scenario)
    else:
        sc = preset(str(scenario))
    if fields:
        sc = make_scenario(sc, **fields)
    return run(sc, plan_source, progress=progress, controller=controller)


def write_outputs(result: Result, outdir: str | Path, figures: bool = True,
                  animation: str | Path | None = None, fps: float = 25.0,
                  dpi: int = 100) -> list[Path]:
    """Write a run: metrics.json, trajectory.npz/.csv, the figures and an animation.

    Parameters
    ----------
    result: what :func:`simulate` returned.
    outdir: output directory (created).
    figures: draw Figures 7-9 / 11-13 (:func:`controller.figures.plot_all`).
    animation: file name (``.mp4`` or ``.gif``) of the animation inside ``outdir``
        (:func:`controller.animate.animate_run`), or None for none.
    fps, dpi: frames per second and resolution of the animation.
    """
    outdir = Path(outdir)
    paths = write_data(result, outdir)
    if figures:
        from controller.figures import plot_all

        paths += plot_all(result, outdir)
    if animation is not None:
        from controller.animate import animate_run

        info = animate_run(outdir, outdir / animation, system=true_system(result.scenario),
                           fps=fps, dpi=dpi, progress=False)
        paths.append(info.path)
    return paths
