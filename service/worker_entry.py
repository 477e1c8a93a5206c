"""Entry point of a solver process, importable without importing the solvers.

The server pickles this function as the target of each worker process; the
heavy :mod:`service.worker` (the solver registry) is imported only in the
forkserver, which preloads it, and so in its children.
"""

from __future__ import annotations

from typing import Any


def main(*args: Any) -> None:
    """Run :func:`service.worker.main` (in the solver process)."""
    from service.worker import main as worker_main

    worker_main(*args)
