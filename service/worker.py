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

- ``("ok", body)``: the body of the 200 answer (bytes, at most
  :data:`INLINE_BYTES`), already encoded in the reply's format (JSON, npz or Arrow);
- a larger body in the reply buffer, where the encoder writes it piece by piece
  (:class:`ReplySink`, :func:`planner.encoding.write_plan`): ``("part", offset,
  size)`` each time another :data:`PART_BYTES` or more are final, then ``("end",
  offset, size)`` with the last piece; offsets only grow, so the server reads and
  sends a part while the worker encodes the next (a chunked HTTP reply,
  :mod:`service.stream`). A body that ends before its first part is just
  ``("end", 0, size)``. The server gives the worker its next job only after it
  has read the whole reply;
- ``("error", status, code, message, field)``: a :class:`planner.errors.PlannerError`,
  mapped to its HTTP answer by :func:`service.error_fields.planner_error_fields`;
- ``("internal", kind, message, traceback)``: anything else: a bug, answered 500
  (after parts were sent: the server aborts the reply).

The reply buffer keeps its pages from one reply to the next (writing into
pages it already has costs half as much as into fresh ones); it is shrunk only
when it holds more than twice the last reply and over :data:`KEEP_BYTES`.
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
from planner.encoding import encode_plan, write_plan
from planner.errors import PlannerError
from service.error_fields import planner_error_fields

_PR_SET_PDEATHSIG = 1
_PR_SET_NAME = 15
INLINE_BYTES = 256 * 1024
"""Bodies up to this size [bytes] travel in the pipe message; larger ones in the reply buffer."""
PART_BYTES = 512 * 1024
"""The worker tells the server about a part of a large reply once this many bytes are final
(the default of ``ROLLING_CONTACTS_STREAM_PART_BYTES``; 0 there: never, whole replies)."""
KEEP_BYTES = 64 * 1024 * 1024
"""The reply buffer may keep up to this many bytes [bytes] beyond twice the last reply."""
_SMALL_WRITE = 64 * 1024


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


def _plan_into(fmt: str, request: Any, sink: ReplySink) -> None:
    """Plan, and encode into the reply buffer piece by piece (the same bytes as :func:`_plan`)."""
    write_plan(planner.plan(request), fmt, sink)


def _allocate(request: Any) -> bytes:
    return planner.allocate(request).model_dump_json().encode()


def _compare(request: Any) -> bytes:
    return planner.compare(request).model_dump_json().encode()


JOBS: dict[str, Callable[[Any], bytes]] = {"plan": partial(_plan, "json"), "plan:npz": partial(_plan, "npz"),
        "plan:arrow": partial(_plan, "arrow"), "allocate": _allocate, "compare": _compare}
STREAMED: dict[str, Callable[[Any, ReplySink], None]] = {
    "plan": partial(_plan_into, "json"), "plan:npz": partial(_plan_into, "npz"),
    "plan:arrow": partial(_plan_into, "arrow")}
"""The jobs that write into the reply buffer as they encode (with one, JOBS is the fallback)."""


def reply_buffer() -> int | None:
    """Open a fresh anonymous memory file (Linux ``memfd``): its descriptor, None elsewhere."""
    create = getattr(os, "memfd_create", None)
    if create is None:  # pragma: no cover - not Linux
        return None
    try:
        return create("rolling-contacts-reply", os.MFD_CLOEXEC)
    except OSError:  # pragma: no cover - no memfd in this kernel or sandbox
        return None


class ReplySink:
    """A seekable binary file over the reply buffer that announces final bytes to the server.

    Encoders write into it (``zipfile`` seeks back to rewrite a member's header, so it
    seeks); :meth:`commit` says that everything written so far is final, and once
    :data:`PART_BYTES` or more are final and not yet announced it sends ``("part",
    offset, size)`` on ``conn`` (``part_bytes``; 0: never). :meth:`finish` gives the
    reply's last message. Writes
    under 64 KB are gathered and written with the next large one (one ``pwritev``).
    """

    def __init__(self, fd: int, conn: Connection, part_bytes: int = PART_BYTES):
        self.fd, self.conn = fd, conn
        self.part_bytes = part_bytes or 1 << 62  # 0: never a part, the whole reply at the end
        self.capacity = 0  # bytes the buffer holds (its file size)
        self.closed = False
        self.reset()

    def reset(self) -> None:
        """Start a new reply at offset 0 (the pages of the last one are reused)."""
        self.pos = self.size = self.sent = 0
        self._pending: list[bytes] = []
        self._pending_at = 0  # the offset of the gathered small writes
        self._pending_bytes = 0

    def writable(self) -> bool:
        """Return True."""
        return True

    def seekable(self) -> bool:
        """Return True (``zipfile`` rewrites each member's header in place)."""
        return True

    def tell(self) -> int:
        """Return the current position [bytes]."""
        return self.pos

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        """Move the position; bytes already announced to the server cannot be rewritten."""
        self.flush()
        base = {os.SEEK_SET: 0, os.SEEK_CUR: self.pos, os.SEEK_END: self.size}[whence]
        self.pos = base + offset
        return self.pos

    def write(self, data: Any) -> int:
        """Write ``data`` (any contiguous buffer) at the position; return its size [bytes]."""
        view = memoryview(data).cast("B")
        n = view.nbytes
        if self.pos < self.sent:
            raise ValueError(f"reply buffer: rewriting offset {self.pos}, already sent up to "
                             f"{self.sent}")
        if self._pending and self.pos != self._pending_at + self._pending_bytes:
            self.flush()
        if n < _SMALL_WRITE:  # gathered (a copy: the caller may reuse its buffer)
            if not self._pending:
                self._pending_at = self.pos
            self._pending.append(bytes(view))
            self._pending_bytes += n
            if len(self._pending) >= 512:  # well under IOV_MAX
                self.flush()
        else:
            self._pwrite([*self._pending, view], self._pending_at if self._pending else self.pos)
            self._pending, self._pending_bytes = [], 0
        self.pos += n
        self.size = max(self.size, self.pos)
        return n

    def flush(self) -> None:
        """Write the gathered small writes into the buffer."""
        if self._pending:
            self._pwrite(self._pending, self._pending_at)
            self._pending, self._pending_bytes = [], 0

    def _pwrite(self, buffers: list[Any], offset: int) -> None:
        total = sum(memoryview(b).nbytes for b in buffers)
        done = os.pwritev(self.fd, buffers, offset)
        if done < total:  # a short write (rare): the rest, one pwrite at a time
            rest = memoryview(b"".join(buffers))
            while done < total:
                done += os.pwrite(self.fd, rest[done:], offset + done)

    def commit(self) -> None:
        """Everything written so far is final: announce it once a part's worth waits."""
        if self.size - self.sent >= self.part_bytes:
            self.flush()
            self.conn.send(("part", self.sent, self.size - self.sent))
            self.sent = self.size

    def finish(self) -> tuple:
        """Return the reply's last message: ``("ok", body)`` if small and nothing was sent, else ``("end", ...)``."""
        self.flush()
        size = self.size
        if self.sent == 0 and size <= INLINE_BYTES:
            message: tuple = ("ok", os.pread(self.fd, size, 0))
        else:
            message = ("end", self.sent, size - self.sent)
        self.capacity = max(self.capacity, size)
        if self.capacity > max(2 * size, KEEP_BYTES):  # the tail beyond the reply is not read
            os.ftruncate(self.fd, size)
            self.capacity = size
        return message


def write_reply(fd: int, body: bytes) -> None:
    """Write ``body`` at the start of the reply buffer ``fd`` (which keeps its size if larger)."""
    view, done = memoryview(body), 0
    while done < len(body):
        done += os.pwrite(fd, view[done:], done)


def _prctl(option: int, *args: object) -> None:
    """Linux: ``prctl(option, *args)`` on this process; elsewhere nothing."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(option, *args)
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass


def _die_with_parent() -> None:
    """Linux: get SIGKILL when the server process dies, so no solve outlives it."""
    _prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def _set_process_name(name: str) -> None:
    """Linux: name this process (``/proc/PID/comm``), so its pool shows in ``ps`` and ``top``."""
    _prctl(_PR_SET_NAME, name.encode()[:15], 0, 0, 0)


_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters
TRIM_BYTES = 32 * 1024 * 1024
"""Freed heap memory a solver process keeps for the next request [bytes] (glibc)."""


def _keep_freed_memory() -> None:
    """Linux (glibc): keep up to :data:`TRIM_BYTES` of freed heap instead of unmapping it.

    A plan allocates numpy temporaries of several MB per request. glibc maps
    allocations over its mmap threshold afresh each time, and trims freed heap over
    128 KB, so every request would fault in and zero those pages again; glibc raises
    both thresholds itself only after the first large block is freed (one 9 MB body
    did that for the one-piece encodings, and does it in a process that plans and
    encodes in one go). Measured in the service: planning the paper took 3 ms more
    CPU in a process whose encodings write in pieces, and the same once both are set.
    """
    try:
        libc = ctypes.CDLL(None)
        libc.mallopt(_M_MMAP_THRESHOLD, TRIM_BYTES // 2)
        libc.mallopt(_M_TRIM_THRESHOLD, TRIM_BYTES)
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        pass


def main(conn: Connection, nice: int, memory_bytes: int, part_bytes: int = PART_BYTES,
         name: str = "") -> None:
    """Serve jobs from ``conn`` until the server closes it (or kills this process).

    ``name`` (at most 15 bytes) is the process name ``ps``, ``top`` and the kernel show.
    """
    _die_with_parent()
    if name:
        _set_process_name(name)
    _keep_freed_memory()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the server, which stops us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if nice:
        os.nice(nice)
    if memory_bytes:
        resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
    shared = reply_buffer()
    conn.send(("ready", describe_backends(), shared is not None))
    sink = None
    if shared is not None:
        reduction.send_handle(conn, shared, os.getppid())
        sink = ReplySink(shared, conn, part_bytes)
    while True:
        try:
            job, request = conn.recv()
        except (EOFError, OSError):
            return
        try:
            if sink is not None and job in STREAMED:
                sink.reset()
                STREAMED[job](request, sink)
                conn.send(sink.finish())
                continue
            body = JOBS[job](request)
            if sink is not None and len(body) > INLINE_BYTES:
                sink.reset()
                sink.write(body)
                conn.send(sink.finish())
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
