"""The solver process: runs planner calls sent over a pipe, one at a time.

A worker is a child of the server process (forked from a ``forkserver`` that
has this module and the solver registry preloaded, so a replacement starts in
milliseconds). It owns nothing the server needs: at the time limit, or when
the client goes away, the server kills it with ``SIGKILL`` and starts another
one, so its CPU and memory are returned to the system at once
(:mod:`service.pool`).

Protocol on the pipe: the worker first sends ``("ready", backends, shared)``
with the description of every installed backend, and, when ``shared`` is true,
the file descriptor of its reply buffer (an anonymous ``memfd``, passed over the
pipe's Unix socket). Then, for each ``(job, request)`` it receives, it sends back
one of

- ``("ok", body)``: the body of the 200 answer (bytes), already encoded in the
  reply's format (JSON, npz or Arrow);
- ``("shared", size)``: the same, for a body over :data:`INLINE_BYTES`: its
  ``size`` bytes are in the reply buffer, which the server reads with one
  ``pread`` before it gives the worker another job. A plan of several MB then
  costs one copy in and one copy out instead of pickling and a pipe transfer
  in 64 KB pieces (about 30 ms for the paper's 9 MB JSON plan);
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
from multiprocessing import reduction
from multiprocessing.connection import Connection
from typing import Any

import planner
from planner.backends import available_backends, get_backend
from planner.encoding import encode_plan
from planner.errors import PlannerError
from service.errors import planner_error_fields

_PR_SET_PDEATHSIG = 1
INLINE_BYTES = 256 * 1024
"""Bodies up to this size [bytes] travel in the pipe message; larger ones in the reply buffer."""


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


def reply_buffer() -> int | None:
    """Open a fresh anonymous memory file (Linux ``memfd``): its descriptor, None elsewhere."""
    create = getattr(os, "memfd_create", None)
    if create is None:  # pragma: no cover - not Linux
        return None
    try:
        return create("rolling-contacts-reply", os.MFD_CLOEXEC)
    except OSError:  # pragma: no cover - no memfd in this kernel or sandbox
        return None


def write_reply(fd: int, body: bytes) -> None:
    """Write ``body`` at the start of the reply buffer ``fd``, sized to it exactly."""
    os.ftruncate(fd, len(body))
    view, done = memoryview(body), 0
    while done < len(body):
        done += os.pwrite(fd, view[done:], done)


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
    shared = reply_buffer()
    conn.send(("ready", describe_backends(), shared is not None))
    if shared is not None:
        reduction.send_handle(conn, shared, os.getppid())
    while True:
        try:
            job, request = conn.recv()
        except (EOFError, OSError):
            return
        try:
            body = JOBS[job](request)
            if shared is not None and len(body) > INLINE_BYTES:
                write_reply(shared, body)
                conn.send(("shared", len(body)))
            else:
                conn.send(("ok", body))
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
