"""The solver process: runs planner calls sent over a pipe, one at a time.

A worker is a child of the server process (forked from a ``forkserver`` that
has this module and the solver registry preloaded, so a replacement starts in
milliseconds). It owns nothing the server needs: at the time limit, or when
the client goes away, the server kills it with ``SIGKILL`` and starts another
one, so its CPU and memory are returned to the system at once
(:mod:`service.pool`).

Protocol on the pipe: the worker first sends ``("ready", backends)`` with the
description of every installed backend; then, for each ``(job, request)`` it
receives, it sends back one of

- ``("ok", body)``: the JSON body of the 200 answer (bytes);
- ``("error", status, code, message, field)``: a :class:`planner.errors.PlannerError`,
  mapped to its HTTP answer by :func:`service.errors.planner_error_fields`;
- ``("internal", kind, message, traceback)``: anything else: a bug, answered 500.
"""

from __future__ import annotations

import ctypes
import os
import resource
import signal
import sys
import traceback
from collections.abc import Callable
from functools import partial
from multiprocessing.connection import Connection
from typing import Any

import planner
from planner.backends import available_backends, get_backend
from planner.encoding import encode_plan
from planner.errors import PlannerError
from service.errors import planner_error_fields

_PR_SET_PDEATHSIG = 1


def describe_backends() -> list[dict[str, Any]]:
    """Name, solver, version and capabilities of every installed backend, reference first."""
    out = []
    for name in available_backends():
        be = get_backend(name)
        c = be.capabilities
        out.append({"name": name, "solver": be.solver, "solver_version": be.version(),
                    "qp": c.qp, "socp": c.socp, "batched": c.batched,
                    "warm_start": c.warm_start})
    return out


def _plan(fmt: str, request: Any) -> bytes:
    """Plan and encode in this process: JSON, npz or Arrow (planner.encoding)."""
    return encode_plan(planner.plan(request), fmt)


def _allocate(request: Any) -> bytes:
    return planner.allocate(request).model_dump_json().encode()


def _compare(request: Any) -> bytes:
    return planner.compare(request).model_dump_json().encode()


JOBS: dict[str, Callable[[Any], bytes]] = {"plan": partial(_plan, "json"), "plan:npz": partial(_plan, "npz"),
        "plan:arrow": partial(_plan, "arrow"), "allocate": _allocate, "compare": _compare}


def _die_with_parent() -> None:
    """Linux: get SIGKILL when the server process dies, so no solve outlives it."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass


def main(conn: Connection, nice: int, memory_bytes: int) -> None:
    """Serve jobs from ``conn`` until the server closes it (or kills this process)."""
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the server, which stops us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if nice:
        os.nice(nice)
    if memory_bytes:
        resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
    conn.send(("ready", describe_backends()))
    while True:
        try:
            job, request = conn.recv()
        except (EOFError, OSError):
            return
        try:
            conn.send(("ok", JOBS[job](request)))
        except PlannerError as exc:
            conn.send(("error", *planner_error_fields(exc)))
        except BaseException as exc:  # noqa: BLE001 - a bug: the server answers 500 and logs it
            try:
                conn.send(("internal", type(exc).__name__, str(exc)[:2000],
                           traceback.format_exc()[-20000:]))
            except (EOFError, OSError):
                return


# Importing this module (the forkserver preloads it) builds the registry once, so every
# forked worker starts with the solver packages imported.
available_backends()
