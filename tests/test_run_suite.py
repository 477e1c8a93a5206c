"""``make test`` runs every test once: the modules beside the xdist workers are exactly the
server-bound groups, and the two halves' exit statuses combine as pytest's would."""

from __future__ import annotations

import re

import pytest

from tests.run_suite import BESIDE, NO_TESTS, ROOT, exit_status, main, paths_in

GROUP = re.compile(r'xdist_group\((?:"(?:service-server|live-server)"|LIVE_SERVER_GROUP)\)')


def test_beside_is_exactly_the_server_bound_groups():
    """A new module of those groups runs beside the workers too (it shares their server),
    and no other module leaves the xdist run."""
    grouped = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "tests").rglob("test_*.py")
                     if GROUP.search(p.read_text()))
    assert sorted(BESIDE) == grouped
    assert all((ROOT / m).is_file() for m in BESIDE)
    assert len(set(BESIDE)) == len(BESIDE)


@pytest.mark.parametrize(("main_rc", "beside_rc", "rc"), [
    (0, 0, 0),
    (0, NO_TESTS, 0),  # -k left nothing beside the workers
    (NO_TESTS, 0, 0),
    (NO_TESTS, NO_TESTS, NO_TESTS),
    (1, 0, 1),
    (0, 1, 1),
    (NO_TESTS, 1, 1),
    (2, 1, 2),  # interrupted
    (0, 3, 3),  # an internal error beside the workers
])
def test_exit_status_of_the_two_halves(main_rc, beside_rc, rc):
    assert exit_status(main_rc, beside_rc) == rc


def test_paths_are_refused_with_a_pointer_to_pytest(capsys):
    assert main(["tests/planner/test_encoding.py", "-x"]) == 4
    err = capsys.readouterr().err
    assert "tests/planner/test_encoding.py" in err and "pytest" in err
    assert main(["tests"]) == 4  # a directory too
    assert "tests" in capsys.readouterr().err


def test_option_values_are_not_taken_for_paths():
    assert paths_in(["-k", "tests", "-x", "-p", "tests", "--ignore", "tests/planner"]) == []
    assert paths_in(["-x", "tests/planner", "tests/service/test_service_e2e.py::test_x"]) == [
        "tests/planner", "tests/service/test_service_e2e.py::test_x"]
