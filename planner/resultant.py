"""The resultant the palms must supply, Eqs. (29)-(30): see :func:`planner.grasp.resultant`.

Kept as a name for existing imports; the formula lives in :mod:`planner.grasp` only.
"""

from planner.grasp import resultant

__all__ = ["resultant"]
