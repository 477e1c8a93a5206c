"""``make test``: the suite on two xdist workers, and beside them the modules that wait.

The modules in :data:`BESIDE` spend most of their time waiting on timers of a real
server: solver time limits, header and body timeouts, a grace period on SIGTERM, a
stream stopped until its limit, a headless browser loading pages. On an xdist worker
those waits leave a core idle, about 11 of the 75 core-seconds a run has on 2 cores.
Run in a pytest process of their own beside the two workers, they overlap the
CPU-bound tests instead. They are the modules of the xdist groups ``service-server``
and ``live-server``: those groups run on one worker anyway (one server each), and
moving the whole ``live-server`` group keeps its one shared server. Every test still
runs once, with the same fixtures and settings. ``tests/test_run_suite.py`` checks
that this list is exactly those groups.

    python tests/run_suite.py [pytest options]   # e.g. -x, -k EXPR, --lf

Options go to both processes. To run some files, call pytest on them directly.
Exit status: 0 when both halves pass, or when a filter left nothing to run in one of
them; otherwise the first non-zero pytest status.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

BESIDE = (
    "tests/service/test_service_server.py",  # service-server: its own server under abuse
    "tests/service/test_service_replies.py",  # live-server: streams stopped mid-way
    "tests/service/test_service_e2e.py",
    "tests/controller/test_convex_http.py",
    "tests/viewer/test_viewer_browser.py",
)
NO_TESTS = 5  # pytest's exit status when nothing was collected (or everything deselected)
# pytest options whose value is the next argument (a value is not a path to refuse)
VALUE_OPTIONS = {"-k", "-m", "-p", "-o", "-W", "-c", "--deselect", "--ignore", "--maxfail",
                 "--tb", "--durations", "--basetemp", "--rootdir", "--junitxml"}


def _pytest(*args: str) -> list[str]:
    return [sys.executable, "-m", "pytest", "-q", *args]


def exit_status(main: int, beside: int) -> int:
    """One exit status for the two halves (see the module docstring)."""
    if {main, beside} <= {0, NO_TESTS}:
        return NO_TESTS if main == beside == NO_TESTS else 0
    return next(rc for rc in (main, beside) if rc not in (0, NO_TESTS))


def _settle(proc: subprocess.Popen) -> int:
    """Wait for a half that was interrupted too to tear down (its servers, its browser;
    at most 30 s), then stop it; its exit status."""
    try:
        return proc.wait(timeout=30)
    except (subprocess.TimeoutExpired, KeyboardInterrupt):
        proc.terminate()
        return proc.wait()


def paths_in(argv: list[str]) -> list[str]:
    """The arguments that name test files or directories (not an option's value)."""
    return [a for prev, a in zip(["", *argv], argv)
            if not a.startswith("-") and prev not in VALUE_OPTIONS
            and (ROOT / a.split("::")[0]).exists()]


def main(argv: list[str]) -> int:
    """Run both halves at once; print the main half as it goes, then the other one."""
    paths = paths_in(argv)
    if paths:
        print(f"run_suite.py takes pytest options only, not paths ({', '.join(paths)}): "
              "run pytest on them directly", file=sys.stderr)
        return 4  # pytest's usage error
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": ""}  # write .pyc: the servers reuse them
    with tempfile.TemporaryFile() as log:
        beside = subprocess.Popen(
            _pytest("-o", "cache_dir=.pytest_cache/beside", *argv, *BESIDE),
            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
        workers = subprocess.Popen(
            _pytest("-n", "2", "--dist", "loadgroup", *(f"--ignore={m}" for m in BESIDE), *argv),
            cwd=ROOT, env=env)
        try:
            main_rc, beside_rc = workers.wait(), beside.wait()
        except KeyboardInterrupt:  # Ctrl-C reached both halves too: let them end their runs
            main_rc, beside_rc = _settle(workers), _settle(beside)
        log.seek(0)
        print(f"\n--- beside the workers: {' '.join(BESIDE)}", flush=True)
        sys.stdout.buffer.write(log.read())
    sys.stdout.flush()
    return exit_status(main_rc, beside_rc)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
