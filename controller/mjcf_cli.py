"""``rolling-contacts mjcf``: write the MuJoCo model of a scenario, at its planned grasp.

Discovered through the entry-point group ``rolling_contacts.commands`` as
``mjcf = "controller.mjcf_cli:register"``. :func:`initial_grasp` gives the grasp a
simulation starts from (the loop's own set-up), which the keyframe holds.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from controller.mjcf import (
    INTEGRATORS,
    MAX_TIME_CONSTANT,
    MAX_TIMESTEP,
    ContactSettings,
    MjcfError,
    load_model,
    mjcf_from_system,
)
from planner.errors import PlannerError


def initial_grasp(scenario="paper"):
    """The scenario's true System, planned grasp q (9,), holding torques (6,), joint friction.

    From :func:`controller.loop.setup` (the rigid plant's start), so the grasp is exactly
    the one a simulation starts from: the planned configuration with the contacts at the
    palm centres, and the torques that hold it with the initial squeeze.
    """
    from controller.loop import setup
    from controller.scenario import make_scenario, preset

    sc = preset(scenario) if isinstance(scenario, str) else scenario
    s = setup(make_scenario(sc, plant="rigid", duration=1.0 / sc.control_rate))
    jf = None
    if sc.coulomb_friction:
        jf = np.r_[s.true.arm1.friction_torque, s.true.arm2.friction_torque]
    return s.true, s.state.q.copy(), np.asarray(s.controller.tau, float).copy(), jf


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``mjcf`` to the ``rolling-contacts`` subcommands (entry point ``mjcf``)."""
    p = subparsers.add_parser(
        "mjcf", help="write the MuJoCo model (MJCF) of the arms and the ball",
        description="Write the MJCF of the two Table 1 arms, their flat palms and the ball, "
                    "with stiff contacts and a keyframe 'initial' at the scenario's planned "
                    "grasp (holding torques in ctrl). View it with "
                    "`python -m mujoco.viewer --mjcf=model.xml`.")
    p.add_argument("-o", "--output", required=True, type=Path, help="output .xml file")
    p.add_argument("--scenario", default="paper",
                   help="paper | experiment | FILE.json: its System and its initial grasp")
    p.add_argument("--timestep", type=float, default=ContactSettings.timestep,
                   help=f"MuJoCo step [s] (<= {MAX_TIMESTEP})")
    p.add_argument("--time-constant", type=float, default=ContactSettings.time_constant,
                   help=f"contact solref time constant [s] (<= {MAX_TIME_CONSTANT})")
    p.add_argument("--integrator", default=ContactSettings.integrator, choices=INTEGRATORS)
    p.add_argument("--impratio", type=float, default=ContactSettings.impratio,
                   help="frictional to normal impedance ratio (>= 1; higher: less creep)")
    p.add_argument("--no-keyframe", action="store_true", help="omit the initial keyframe")
    p.set_defaults(func=cmd_mjcf)
    return p


def cmd_mjcf(args) -> int:
    settings = ContactSettings(timestep=args.timestep, time_constant=args.time_constant,
                               integrator=args.integrator,
                               impratio=args.impratio)
    try:
        settings.validate()
        system, q0, tau0, joint_friction = initial_grasp(args.scenario)
        xml = mjcf_from_system(system, settings, joint_friction=joint_friction,
                               keyframe_qpos=None if args.no_keyframe else q0,
                               keyframe_ctrl=None if args.no_keyframe else tau0)
        load_model(xml)  # it must compile and pass the checks before it is written
    except (MjcfError, PlannerError, FileNotFoundError, TypeError) as exc:
        print(f"rolling-contacts mjcf: error: {exc}", file=sys.stderr)
        return 2
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(xml)
    print(f"wrote {args.output} (timestep {settings.timestep:g} s, solref time constant "
          f"{settings.time_constant:g} s, mu {system.ball.mu:g}, keyframe "
          f"{'none' if args.no_keyframe else 'initial'})")
    return 0
