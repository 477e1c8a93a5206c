"""Low-overhead evaluation of compiled CasADi functions (one vector in, one vector out).

``Function.__call__`` converts numpy arrays to DM and back, which costs more than
evaluating the small plant functions; the buffer interface reuses two numpy
arrays instead.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class FastFunction:
    def __init__(self, f: ca.Function):
        if f.n_in() != 1 or f.n_out() != 1:
            raise ValueError("FastFunction wraps one-input, one-output functions")
        self.f = f
        self._x = np.zeros(f.nnz_in(0))
        self._r = np.zeros(f.nnz_out(0))
        self._buf, self._eval = f.buffer()
        self._buf.set_arg(0, memoryview(self._x))
        self._buf.set_res(0, memoryview(self._r))

    def __call__(self, x) -> np.ndarray:
        self._x[:] = x
        self._eval()
        return self._r.copy()
