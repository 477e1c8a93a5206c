"""Large replies travel from the solver process through its reply buffer, unchanged (issue 13).

A body over ``service.worker.INLINE_BYTES`` is written by the worker into its
memfd and read by the server with one ``pread`` (:mod:`service.worker`,
:func:`service.pool.read_reply`); these tests hold that the HTTP body is then
byte for byte the in-process encoding of the same plan, in every format.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import planner
from planner.encoding import MEDIA_TYPES, decode_plan, encode_plan
from planner.models import Plan
from service.pool import read_reply
from service.worker import INLINE_BYTES, reply_buffer, write_reply

# 1001 samples (the test server's limit): every format is over INLINE_BYTES.
LONG = {"trajectory": {"kind": "sinusoid", "duration": 1.0, "rate": 1000.0}}


@pytest.fixture(scope="module")
def reference() -> Plan:
    return planner.plan(LONG)


def _with_solve_time(plan: Plan, seconds: float) -> Plan:
    """``plan`` with the solver's wall time replaced (the one field that differs per run)."""
    return plan.model_copy(update={"solver": plan.solver.model_copy(
        update={"solve_time_s": seconds})})


@pytest.mark.parametrize("fmt", ["json", "npz", "arrow"])
def test_large_reply_is_the_in_process_encoding_byte_for_byte(app, client, reference, fmt):
    r = client.post("/v1/plans", json=LONG, headers={"Accept": MEDIA_TYPES[fmt],
                                                     "Accept-Encoding": "identity"})
    assert r.status_code == 200, r.text
    assert len(r.content) > INLINE_BYTES  # so it went through the reply buffer
    got = decode_plan(r.content, fmt)
    for name in Plan.model_fields:
        a, b = getattr(got, name), getattr(reference, name)
        if isinstance(a, np.ndarray):
            assert a.dtype.kind == b.dtype.kind and a.shape == b.shape, name
            if a.dtype.kind == "f":
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=name)
            else:
                assert np.array_equal(a, b), name
    # apart from the solver's own wall time, the bytes are the in-process encoding's
    expected = encode_plan(_with_solve_time(reference, got.solver.solve_time_s), fmt)
    assert r.content == expected
    # and the worker's reply buffer holds exactly that body
    sizes = [os.fstat(w.reply_fd).st_size for w in app.state.pools["small"].workers
             if w.reply_fd is not None]
    assert len(r.content) in sizes


def test_reply_buffer_round_trip_grows_and_shrinks():
    fd = reply_buffer()
    assert fd is not None, "os.memfd_create is expected on Linux"
    try:
        for size in (3 * INLINE_BYTES + 7, 10, 0, INLINE_BYTES + 1):
            body = os.urandom(size)
            write_reply(fd, body)
            assert os.fstat(fd).st_size == size  # sized to the reply: no stale tail kept
            assert read_reply(fd, size) == body
    finally:
        os.close(fd)
