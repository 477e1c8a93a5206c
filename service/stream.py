"""Large replies sent while the solver process still encodes them (chunked transfer, issue 13).

The worker writes a large plan into its reply buffer piece by piece and names
each final part on its pipe (:mod:`service.worker`). :class:`StreamedReply`
sends the 200 headers at the first part (no ``Content-Length``: uvicorn frames
the body with ``Transfer-Encoding: chunked``), then each part as it arrives, so
the HTTP transfer overlaps the encoding instead of following it. The body is
byte for byte what the worker would have sent whole. The worker's pool slot is
held until the last part is read (:meth:`service.pool.Pool.release`).

What cannot be said once the headers are out is said by ending the connection
without the terminating chunk, so a client sees an incomplete body (an error)
and never a truncated success; each case is logged:

- the solver time limit (it counts to the end of the stream): before the headers,
  504 as for any request; after, the worker is killed and replaced;
- the client goes away: the worker is killed and replaced (if it had not
  finished), as for an abandoned solve;
- the worker dies, or reports an error after its first part: the worker is
  replaced (a dead one) or released (an error it answered).
"""

from __future__ import annotations

import asyncio
import contextlib

from starlette.responses import Response
from starlette.types import Receive, Scope, Send

from service.errors import ServiceError, error_response, log
from service.pool import Pool, Worker, WorkerDied

MAX_SEND_BYTES = 2 * 1024 * 1024
"""Parts that wait on the pipe are sent together up to this size [bytes]. uvicorn holds one
send at a time beyond what the socket takes, so this bounds a slow client's share of memory."""


class StreamAborted(Exception):
    """The worker answered something other than a part after the stream had begun."""


async def disconnected(receive: Receive) -> None:
    """Return when the client has gone (the ASGI ``http.disconnect`` message)."""
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            return


class StreamedReply(Response):
    """A 200 whose body is the worker's parts, sent as they come (see the module docstring).

    Parameters
    ----------
    pool, worker : Pool, Worker
        The worker that is writing the reply, and its pool (the slot is released or
        the worker replaced when the stream ends).
    first : tuple
        The worker's first message, ``("part", offset, size)``.
    media_type : str
        The reply's media type.
    deadline : float
        The request's time limit on the event loop's clock [s].
    job : str
        The job's name, for the log.
    limit : float
        The solver time limit [s], for the messages.
    """

    def __init__(self, pool: Pool, worker: Worker, first: tuple, media_type: str,
                 deadline: float, job: str, limit: float):
        self.status_code = 200
        self.media_type = media_type
        self.background = None
        self.init_headers(None)  # no body here: no Content-Length, so chunked
        self.pool, self.worker, self.first = pool, worker, first
        self.deadline, self.job, self.limit = deadline, job, limit
        self.started = False  # the headers went out
        self.ended = False  # the worker sent its last part: it is idle
        self.sent = 0  # body bytes handed to the server

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Send the parts; on any failure end the connection (see the module docstring)."""
        pump = asyncio.ensure_future(self._pump(send))
        gone = asyncio.ensure_future(disconnected(receive))
        timed_out = False
        try:
            async with asyncio.timeout_at(self.deadline):
                await asyncio.wait({pump, gone}, return_when=asyncio.FIRST_COMPLETED)
        except TimeoutError:
            timed_out = True
        except BaseException:  # the server is cancelling the request (shutdown)
            gone.cancel()
            pump.cancel()
            with contextlib.suppress(BaseException):  # let it leave its reader on the pipe
                await asyncio.wait({pump}, timeout=1.0)
            await self._finish_worker(healthy=False)
            raise
        gone.cancel()
        if pump.done() and not pump.cancelled() and pump.exception() is None:
            # the body is whole (the server holds the buffer's descriptor); a process that died
            # after its last part is replaced, not handed to the next request
            await self._finish_worker(healthy=self.worker.alive())
            return
        pump.cancel()
        with contextlib.suppress(BaseException):
            await pump
        failure = None if pump.cancelled() else pump.exception()
        healthy = (self.ended or isinstance(failure, StreamAborted)) and self.worker.alive()
        pid = self.worker.pid
        if timed_out:
            log.error("time limit of %g s reached while streaming a %s (%d bytes sent); "
                      "solver process %d stopped, connection ended", self.limit, self.job,
                      self.sent, pid)
        elif gone.done():
            log.info("client went away during a streamed %s (%d bytes sent); solver "
                     "process %d %s", self.job, self.sent, pid,
                     "was done" if self.ended else "stopped")
        elif isinstance(failure, WorkerDied):
            log.error("solver process died while streaming a %s (%d bytes sent): %s; "
                      "connection ended", self.job, self.sent, failure)
        else:
            log.error("streaming a %s failed after %d bytes (%s: %s); connection ended",
                      self.job, self.sent, type(failure).__name__, failure)
        await self._finish_worker(healthy)
        if timed_out and not self.started:  # nothing sent yet: the usual 504
            err = time_limit_error(self.limit)
            await error_response(err.status, err.code, err.message)(scope, receive, send)
        # otherwise return without the final chunk: uvicorn closes the connection

    async def _pump(self, send: Send) -> None:
        kind, offset, size = self.first
        await send({"type": "http.response.start", "status": 200, "headers": self.raw_headers})
        self.started = True
        while True:
            body = self.worker.read(offset, size)
            if kind == "end":
                self.ended = True
            await send({"type": "http.response.body", "body": body,
                        "more_body": kind != "end"})
            self.sent += size
            if kind == "end":
                return
            kind, offset, size = self._checked(await self.worker.receive())
            while kind == "part" and size < MAX_SEND_BYTES and self.worker.conn.poll():
                # parts already waiting go out in one send, up to MAX_SEND_BYTES
                kind, more_at, more = self._checked(await self.worker.receive())
                if more_at != offset + size:
                    raise StreamAborted(f"part at {more_at} after {offset} + {size} bytes")
                size += more

    def _checked(self, message: tuple) -> tuple:
        """Return ``message`` if it is a part or the end; else log it, raise :class:`StreamAborted`."""
        kind, *rest = message
        if kind in ("part", "end"):
            return message
        if kind == "internal":
            log.error("internal error in a streamed %s (%s: %s); solver traceback:\n%s",
                      self.job, *rest)
            raise StreamAborted(f"internal error ({rest[0]})")
        raise StreamAborted(f"the solver process answered {kind!r} mid-stream: {rest}")

    async def _finish_worker(self, healthy: bool) -> None:
        """Release a worker that is idle; kill and replace one that may still run."""
        if healthy:
            self.pool.release(self.worker)
            return
        await stop_worker(self.pool, self.worker)


def time_limit_error(limit: float) -> ServiceError:
    """Build the 504 ``solver_time_limit`` of a request stopped at ``limit`` [s]."""
    return ServiceError(
        504, "solver_time_limit",
        f"the request took longer than the solver time limit of {limit:g} s "
        "(ROLLING_CONTACTS_SOLVER_TIME_LIMIT_S); the work was stopped. Shorten the "
        "trajectory or pick a faster backend",
    )


async def stop_worker(pool: Pool, worker: Worker) -> None:
    """Kill the worker and wait until it has gone; the replacement starts in the background."""
    worker.kill()
    with contextlib.suppress(BaseException):
        await asyncio.shield(worker.reap())
    task = asyncio.get_running_loop().create_task(pool.replace(worker))
    request_tasks.add(task)
    task.add_done_callback(request_tasks.discard)


request_tasks: set[asyncio.Task] = set()
