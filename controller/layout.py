"""Named layouts of the flat vectors the compiled CasADi functions take and return.

A compiled function takes one vector and returns one (see :mod:`controller._casadi`);
a :class:`Layout` names its blocks, so code reads ``OUT.get(o, "q")`` instead of
``o[65:74]``. Matrix blocks are stored column-major, as ``casadi.vec`` does.
"""

from __future__ import annotations

from math import prod

import casadi as ca
import numpy as np


class Layout:
    """Ordered named blocks of a flat vector; each block a shape (n,) or (rows, cols)."""

    def __init__(self, **shapes: int | tuple[int, ...]):
        self.shapes = {k: (v,) if isinstance(v, int) else tuple(v) for k, v in shapes.items()}
        self.slices: dict[str, slice] = {}
        off = 0
        for k, shp in self.shapes.items():
            self.slices[k] = slice(off, off + prod(shp))
            off += prod(shp)
        self.size = off

    def symbols(self, name: str = "x"):
        """A fresh SX vector of this layout and its blocks by name (matrices reshaped)."""
        x = ca.SX.sym(name, self.size)
        return x, self.split(x)

    def split(self, x) -> dict:
        """Blocks of a vector (SX or numpy) by name; matrix blocks column-major."""
        out = {}
        for k, shp in self.shapes.items():
            v = x[self.slices[k]]
            if len(shp) == 2:
                v = ca.reshape(v, *shp) if isinstance(v, ca.SX) else np.reshape(v, shp, order="F")
            out[k] = v
        return out

    def get(self, x, name: str):
        """One block of a numeric vector (matrices column-major)."""
        v = x[self.slices[name]]
        shp = self.shapes[name]
        return np.reshape(v, shp, order="F") if len(shp) == 2 else v

    def stack(self, **blocks):
        """The SX vector of named blocks, in layout order (each block flattened column-major)."""
        if set(blocks) != set(self.shapes):
            raise KeyError(f"blocks {sorted(blocks)} do not match layout {list(self.shapes)}")
        return ca.vertcat(*[ca.vec(ca.SX(blocks[k])) for k in self.shapes])

    def pack(self, **blocks) -> np.ndarray:
        """A numeric vector from named blocks, in layout order."""
        if set(blocks) != set(self.shapes):
            raise KeyError(f"blocks {sorted(blocks)} do not match layout {list(self.shapes)}")
        return np.concatenate([np.ravel(np.asarray(blocks[k], dtype=float), order="F")
                               for k in self.shapes])


#: One arm's 14 parameters (Table 1): base, link lengths, masses, COM distances, inertias.
ARM = Layout(base=2, l=3, m=3, c=3, I=3)
#: The models' parameter vector (:meth:`controller.arms.System.vector`).
PARAMS = Layout(arm1=ARM.size, arm2=ARM.size, R=1, m=1, I=1, g=2)
