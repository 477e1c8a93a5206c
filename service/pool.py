"""Solver processes, one pool per cost class, killed and replaced when a solve must stop.

Python threads cannot be stopped, so a solve runs in a worker *process*
(:mod:`service.worker`). A request holds one worker for as long as the work
runs: when it answers, the worker goes back to the pool; at the time limit,
or when the client goes away, the worker is killed (``SIGKILL``), reaped, and
a fresh one is forked in its place before the slot is given out again. The
slot is therefore held until the work has really ended, and the memory and CPU
of an abandoned solve go back to the system at once. An idle worker that died
(killed from outside, as by the OOM killer) is found when it is next taken, and
replaced in the same way instead of being handed to the request.

Each pool has a bounded FIFO queue of waiting requests; when it is full the
request is refused at once (:class:`QueueFull`, answered 503 with
``Retry-After``). Small and large requests (by estimated cost) have separate
pools, so cheap requests never wait behind expensive ones; the large pool's
processes also run at a lower CPU priority (``nice``).

Workers fork from a ``multiprocessing`` forkserver that has preloaded the
solver packages, so a replacement is ready in milliseconds and the server's
own process never imports a solver.
"""

from __future__ import annotations

import asyncio
import collections
import logging
import multiprocessing
import os
import signal
import threading
from multiprocessing import reduction
from typing import Any

log = logging.getLogger("service")

_CTX = multiprocessing.get_context("forkserver")
_CTX.set_forkserver_preload(["service.worker"])


def _ensure_forkserver() -> None:
    """Start the forkserver, if it is not running, without the working directory on its path.

    Python 3.11's forkserver runs ``python -c ...``, whose ``sys.path`` starts with the
    working directory and ignores the parent's path, so a server started from a
    directory holding a ``service/`` package of its own would preload and fork *that*
    ``service.worker``. ``PYTHONSAFEPATH`` (Python 3.11+) leaves the directory out.
    """
    from multiprocessing import forkserver

    old = os.environ.get("PYTHONSAFEPATH")
    os.environ["PYTHONSAFEPATH"] = "1"
    try:
        forkserver.ensure_running()
    finally:
        if old is None:
            os.environ.pop("PYTHONSAFEPATH", None)
        else:
            os.environ["PYTHONSAFEPATH"] = old
# One BLAS thread per solver process: the pools are the parallelism.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def process_name(pool: str) -> str:
    """Return the OS name of ``pool``'s solver processes (``ps``, ``top``; at most 15 bytes)."""
    return f"rc-solver-{pool}"[:15]


class QueueFull(Exception):
    """The pool's queue is full."""


class WorkerDied(Exception):
    """The solver process ended without an answer (killed by the OS, crashed)."""


class Stopped(Exception):
    """The pool is shut down."""


class Worker:
    """One solver process and the server's end of its pipe."""

    def __init__(self, pool: str, nice: int, memory_bytes: int, part_bytes: int = 512 * 1024):
        from service import worker_entry

        _ensure_forkserver()
        self.conn, child = _CTX.Pipe(duplex=True)
        self.proc = _CTX.Process(target=worker_entry.main,
                                 args=(child, nice, memory_bytes, part_bytes,
                                       process_name(pool)),
                                 name=f"rolling-contacts-solver-{pool}", daemon=True)
        self.proc.start()
        child.close()
        self.backends: list[dict[str, Any]] | None = None
        self.reply_fd: int | None = None  # the worker's reply buffer (service.worker)

    @property
    def pid(self) -> int:
        """The process id."""
        return self.proc.pid or 0

    def wait_ready(self) -> list[dict[str, Any]]:
        """Block until the worker has started; return its backend descriptions."""
        kind, backends, shared = self.conn.recv()
        assert kind == "ready"
        if shared:
            self.reply_fd = reduction.recv_handle(self.conn)
        self.backends = backends
        return backends

    async def call(self, job: str, request: Any) -> tuple:
        """Send a job and wait, without blocking the event loop, for the first answer.

        A whole reply comes back as ``("ok", body)`` (read from the reply buffer if it
        was there), an ``("error", ...)`` or ``("internal", ...)``; a streamed one as
        its first ``("part", offset, size)``: read it with :meth:`read`, and the next
        messages with :meth:`receive`, up to ``("end", offset, size)``.
        """
        self.conn.send((job, request))
        answer = await self.receive()
        if answer[0] == "end":  # the whole body is in the reply buffer: one copy out
            return ("ok", self.read(answer[1], answer[2]))
        return answer

    async def receive(self) -> tuple:
        """Wait, without blocking the event loop, for the worker's next message; return it."""
        fd = self.conn.fileno()
        if not self.conn.poll():
            loop = asyncio.get_running_loop()
            readable = loop.create_future()
            loop.add_reader(fd, _resolve, readable)
            try:
                await readable
            finally:
                loop.remove_reader(fd)
            os.set_blocking(fd, True)  # uvloop's add_reader makes it non-blocking
        try:
            return self.conn.recv()
        except (EOFError, OSError):
            raise WorkerDied(f"solver process {self.pid} ended with code "
                             f"{self.proc.exitcode}") from None

    def read(self, offset: int, size: int) -> bytes:
        """Read ``size`` bytes of the reply buffer from ``offset``."""
        try:
            return read_reply(self.reply_fd, size, offset)
        except OSError as exc:  # closed by a shutdown meanwhile
            raise WorkerDied(f"reply buffer of solver process {self.pid}: {exc}") from None

    def alive(self) -> bool:
        """Whether a worker between jobs still runs: no exit status, and its pipe open.

        Between jobs a worker sends nothing, so a readable pipe is its end of file (the
        exit status, which comes through the forkserver, may come later).
        """
        try:
            return self.proc.exitcode is None and not self.conn.poll()
        except (OSError, ValueError):  # closed meanwhile
            return False

    def kill(self) -> None:
        """SIGKILL the process (idempotent)."""
        if self.proc.exitcode is None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    async def reap(self) -> None:
        """Wait, without blocking the loop, until the killed process has gone."""
        loop = asyncio.get_running_loop()
        gone = loop.create_future()
        fd = self.proc.sentinel
        loop.add_reader(fd, _resolve, gone)
        try:
            if self.proc.exitcode is None:
                await gone
        finally:
            loop.remove_reader(fd)
        self.proc.join()
        self.close()

    def close(self) -> None:
        """Close the pipe and the reply buffer (the process has gone)."""
        self.conn.close()
        if self.reply_fd is not None:
            os.close(self.reply_fd)
            self.reply_fd = None


class Pool:
    """``size`` workers of one cost class and a FIFO queue of at most ``queue`` requests."""

    def __init__(self, name: str, size: int, queue: int, nice: int = 0, memory_bytes: int = 0,
                 part_bytes: int = 512 * 1024):
        self.name, self.size, self.queue = name, size, queue
        self.nice, self.memory_bytes, self.part_bytes = nice, memory_bytes, part_bytes
        self._lock = threading.Lock()
        self._idle: list[Worker] = []
        self._waiters: collections.deque[tuple[asyncio.AbstractEventLoop, asyncio.Future]] = (
            collections.deque())
        self.workers: set[Worker] = set()
        self.busy = 0
        self.stopped = False
        self._replacing: set[asyncio.Task] = set()  # replacements of workers found dead

    # ------------------------------------------------------------------ life cycle

    def _new_worker(self) -> Worker:
        w = Worker(self.name, self.nice, self.memory_bytes, self.part_bytes)
        w.wait_ready()
        return w

    def start(self) -> list[dict[str, Any]]:
        """Start the workers (blocking: call it off the event loop); their backends."""
        started = [Worker(self.name, self.nice, self.memory_bytes, self.part_bytes)
                   for _ in range(self.size)]
        backends = [w.wait_ready() for w in started]
        with self._lock:
            self.workers.update(started)
            self._idle.extend(started)
        return backends[0]

    def stop(self) -> None:
        """Kill every worker and refuse every waiter."""
        with self._lock:
            self.stopped = True
            workers, self._idle = list(self.workers), []
            waiters, self._waiters = list(self._waiters), collections.deque()
        for loop, fut in waiters:
            loop.call_soon_threadsafe(_fail, fut, Stopped())
        for w in workers:
            w.kill()
        for w in workers:
            w.proc.join(timeout=5)
            w.close()

    def pids(self) -> list[int]:
        """Process ids of the current workers."""
        with self._lock:
            return sorted(w.pid for w in self.workers)

    # ------------------------------------------------------------------ slots

    async def acquire(self) -> Worker:
        """Take an idle worker, waiting in FIFO order; :class:`QueueFull` if the queue is full.

        An idle worker that has died is not handed out: its slot stays taken, it is
        replaced in the background (:meth:`replace`), and the request waits for a worker.
        """
        loop = asyncio.get_running_loop()
        dead: list[Worker] = []
        found: Worker | None = None
        with self._lock:
            if self.stopped:
                raise Stopped()
            while found is None and self._idle and not self._waiters:
                worker = self._idle.pop()
                self.busy += 1
                if worker.alive():
                    found = worker
                else:
                    dead.append(worker)
            if found is None:
                if len(self._waiters) >= self.queue and not dead:
                    raise QueueFull()
                fut: asyncio.Future = loop.create_future()
                self._waiters.append((loop, fut))
        for worker in dead:
            log.warning("%s solver process %d died while idle (exit code %s); replacing it",
                        self.name, worker.pid, worker.proc.exitcode)
            task = loop.create_task(self.replace(worker))
            self._replacing.add(task)
            task.add_done_callback(self._replacing.discard)
        if found is not None:
            return found
        try:
            return await fut
        except BaseException:
            with self._lock:
                try:
                    self._waiters.remove((loop, fut))
                    handed = None
                except ValueError:  # already handed a worker, or failed
                    handed = fut.result() if fut.done() and not fut.cancelled() \
                        and fut.exception() is None else None
            if handed is not None:
                self.release(handed)
            raise

    def release(self, worker: Worker) -> None:
        """Give a healthy worker to the next waiter, or back to the idle list."""
        with self._lock:
            if self.stopped:
                worker.kill()
                return
            while self._waiters:
                loop, fut = self._waiters.popleft()
                if not fut.done():
                    loop.call_soon_threadsafe(_hand, fut, worker, self)
                    return
            self.busy -= 1
            self._idle.append(worker)

    async def replace(self, worker: Worker) -> None:
        """Kill ``worker``, wait until it has gone, then fork a replacement and release it.

        The caller's slot stays taken until the replacement is ready.
        """
        worker.kill()
        await worker.reap()
        with self._lock:
            self.workers.discard(worker)
            if self.stopped:
                return
        fresh = await asyncio.to_thread(self._new_worker)
        with self._lock:
            self.workers.add(fresh)
        self.release(fresh)

    def stats(self) -> dict[str, int]:
        """Workers, busy workers and waiting requests."""
        with self._lock:
            return {"workers": len(self.workers), "busy": self.busy,
                    "queued": len(self._waiters)}


def read_reply(fd: int | None, size: int, offset: int = 0) -> bytes:
    """Read ``size`` bytes of a worker's reply buffer from ``offset``."""
    if fd is None:  # pragma: no cover - the worker only uses it when it has one
        raise WorkerDied("a shared reply from a solver process without a reply buffer")
    parts, done = [b""], 0
    while done < size:  # one pread up to 2 GB on Linux
        part = os.pread(fd, size - done, offset + done)
        if not part:
            raise WorkerDied(f"the reply buffer ended at {offset + done} of {offset + size} bytes")
        parts.append(part)
        done += len(part)
    return parts[1] if len(parts) == 2 else b"".join(parts)


def _hand(fut: asyncio.Future, worker: Worker, pool: Pool) -> None:
    if fut.done():  # cancelled meanwhile: pass the worker on
        pool.release(worker)
    else:
        fut.set_result(worker)


def _resolve(fut: asyncio.Future) -> None:
    if not fut.done():
        fut.set_result(None)


def _fail(fut: asyncio.Future, exc: BaseException) -> None:
    if not fut.done():
        fut.set_exception(exc)
