"""Run planner calls in the solver processes of a cost class, bounded in number and in time.

:func:`run_solve` takes a worker of the request's pool (waiting in its bounded
queue, or 503 ``overloaded`` with ``Retry-After`` when the queue is full), sends
it the job and waits for the answer, the client's disconnection or the time
limit, whichever comes first. At the limit (504 ``solver_time_limit``) or on
disconnection the worker is killed, reaped and replaced
(:meth:`service.pool.Pool.replace`): the work stops, and the slot is held until
it has. The limit counts the time spent queued, and for a reply streamed while
the worker encodes it (:mod:`service.stream`) it runs to the end of the stream.

Only :class:`planner.errors.PlannerError` subclasses become 4xx (mapped in the
worker by :func:`service.error_fields.planner_error_fields`); any other exception in
a worker is a bug: logged with the worker's traceback and answered 500
``internal_error``.
"""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import Request, Response

from service.errors import ServiceError, fields_response, log
from service.pool import Pool, QueueFull, Stopped, Worker, WorkerDied
from service.stream import StreamedReply, disconnected, stop_worker, time_limit_error


class ClientGone(Exception):
    """The client closed the connection before the answer."""


def pools_or_503(request: Request) -> dict[str, Pool]:
    """Return the app's pools; 503 ``not_ready`` while the solver processes start."""
    state = request.app.state
    if not state.ready:
        raise ServiceError(503, "not_ready", "the solver processes are still starting; retry",
                           headers={"Retry-After": "1"})
    return state.pools


async def _answer(worker: Worker, job: str, payload: Any, request: Request) -> tuple:
    call = asyncio.ensure_future(worker.call(job, payload))
    gone = asyncio.ensure_future(disconnected(request.receive))
    try:
        await asyncio.wait({call, gone}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        gone.cancel()
        if not call.done():
            call.cancel()
    if call.done() and not call.cancelled():
        return call.result()
    raise ClientGone()


async def run_solve(request: Request, cost_class: str, job: str, payload: Any,
                    media_type: str = "application/json") -> Response:
    """``job`` on ``payload`` in a worker of pool ``cost_class``; the HTTP answer.

    A successful answer is sent as the worker encoded it, with ``media_type``: whole,
    or, for a large one, streamed as the worker writes it (:class:`StreamedReply`).
    """
    settings = request.app.state.settings
    pool = pools_or_503(request)[cost_class]
    limit = settings.solver_time_limit_s
    deadline = asyncio.get_running_loop().time() + limit
    worker: Worker | None = None
    try:
        async with asyncio.timeout_at(deadline):
            worker = await pool.acquire()
            answer = await _answer(worker, job, payload, request)
    except QueueFull:
        retry = max(1, round(limit / 4))
        raise ServiceError(
            503, "overloaded",
            f"the queue of {cost_class} requests is full ({pool.queue} waiting, "
            f"ROLLING_CONTACTS_{cost_class.upper()}_QUEUE); retry after {retry} s",
            headers={"Retry-After": str(retry)},
        ) from None
    except Stopped:
        raise ServiceError(503, "not_ready", "the server is shutting down",
                           headers={"Retry-After": "1"}) from None
    except BaseException as exc:  # time limit, client gone, worker died, server cancelled
        if worker is not None:
            await stop_worker(pool, worker)
        if isinstance(exc, TimeoutError):
            raise time_limit_error(limit) from None
        if isinstance(exc, ClientGone) and worker is not None:
            log.info("client went away during a %s; solver process %d stopped", job, worker.pid)
            return Response(status_code=499)
        if isinstance(exc, WorkerDied):
            log.error("solver process died during a %s: %s", job, exc)
            raise ServiceError(500, "internal_error",
                               f"the solver process died ({exc}); please report this request",
                               headers={"Connection": "close"}) from None
        raise
    kind, *rest = answer
    if kind == "part":  # the slot stays taken until the stream has ended
        return StreamedReply(pool, worker, tuple(answer), media_type, deadline, job, limit)
    pool.release(worker)
    if kind == "ok":
        return Response(rest[0], media_type=media_type)
    if kind == "error":
        return fields_response(*rest)
    name, message, tb = rest
    log.error("internal error in a %s (%s: %s); solver traceback:\n%s", job, name, message, tb)
    raise ServiceError(500, "internal_error",
                       f"internal error ({name}); please report this request",
                       headers={"Connection": "close"})
