"""GET /viewer in a real headless chromium, served by a real uvicorn on 127.0.0.1.

The page loads with no network but loopback, plans the paper's scenario with a POST of
its own, plays it, draws the ball where Eq. (35) puts it (x_O = 0 at t = 0, 0.4 m at
t = 2 s), changes its canvas between two slider positions, draws the arms with the same
inverse kinematics as controller/animate.py, and logs no console error. A screenshot is
written to out/viewer.png. The same browser then renders the server's own /docs and
/redoc offline (last, as it leaves /viewer).
"""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import numpy as np
import pytest

import planner
from controller.animate import BALL_COLOUR, scene_from_plan
from controller.arms import System
from tests.browser import Chromium
from tests.live_server import http_get

ROOT = Path(__file__).resolve().parents[2]
BALL_RGB = [int(BALL_COLOUR[i:i + 2], 16) for i in (1, 3, 5)]
pytestmark = pytest.mark.xdist_group("live-server")  # one server (tests/conftest.py)


@pytest.fixture(scope="module")
def server(live_server):
    return live_server


@pytest.fixture(scope="module")
def page(server):
    browser = Chromium()
    try:
        browser.watch()
        browser.send("Page.navigate", url=f"{server}/viewer")
        browser.wait_for("window.viewer !== undefined && (viewer.loaded || viewer.error)")
        yield browser
    finally:
        browser.close()


def _canvas(page) -> str:
    return page.evaluate("document.getElementById('scene').toDataURL()")


def _pixel(page, x: float, y: float) -> list[int]:
    """RGB of the scene canvas at the world point (x, y) [m]."""
    return page.evaluate(
        f"(() => {{ const p = viewer.worldToCanvas({x}, {y}); return Array.from("
        f"document.getElementById('scene').getContext('2d')"
        f".getImageData(Math.round(p[0]), Math.round(p[1]), 1, 1).data).slice(0, 3); }})()")


def _slide(page, k: int) -> None:
    page.evaluate(f"(() => {{ const s = document.getElementById('slider'); s.value = '{k}';"
                  f" s.dispatchEvent(new Event('input')); }})()")


def test_viewer_plays_the_paper_plan_offline(page, server):
    assert page.evaluate("viewer.error") is None
    assert page.evaluate("viewer.samples") == 8001
    # play: the cursor moves on its own, then pause stops it
    page.evaluate("viewer.play()")
    page.wait_for("viewer.index > 150", timeout=30)
    page.evaluate("viewer.pause()")
    assert page.evaluate("viewer.playing") is False
    # two slider positions draw different pictures, the ball where Eq. (35) puts it
    _slide(page, 0)
    at_0 = _canvas(page)
    assert "t = 0.000 s" in page.evaluate("document.getElementById('status').textContent")
    top = 0.3 + 0.08  # a point inside the ball's upper half, clear of cones and arrows
    assert _pixel(page, 0.0, top) == BALL_RGB
    assert _pixel(page, 0.4, top) != BALL_RGB
    _slide(page, 2000)
    at_2 = _canvas(page)
    assert at_2 != at_0
    status = page.evaluate("document.getElementById('status').textContent")
    assert "t = 2.000 s" in status and "status ok" in status
    assert _pixel(page, 0.4, top) == BALL_RGB
    assert _pixel(page, 0.0, top) != BALL_RGB
    # nothing but the page's own server was asked for anything
    urls = page.requested_urls()
    assert f"{server}/viewer" in urls and f"{server}/v1/plans" in urls
    foreign = [u for u in urls if not u.startswith((server, "data:", "blob:"))]
    assert foreign == []
    page.screenshot(ROOT / "out" / "viewer.png")
    assert page.console_errors() == []


def test_viewer_arms_match_the_python_kinematics(page):
    """Table 1 geometry and the inverse kinematics of the page agree with controller/."""
    system = System()
    arms = page.evaluate("viewer.ARMS")
    for js, arm in zip(arms, (system.arm1, system.arm2)):
        assert js["base"] == list(arm.base) and js["lengths"] == list(arm.lengths)
    from planner.arms import DEFAULT_ELBOWS

    assert [a["branch"] for a in arms] == list(DEFAULT_ELBOWS)
    assert page.evaluate("viewer.PALM_HALF_LENGTH") == system.palm_half_length
    scene = scene_from_plan(planner.plan(json.loads((ROOT / "examples" / "paper.json")
                                                    .read_text())))
    for k in (0, 2000, 5555, 8000):
        np.testing.assert_allclose(page.evaluate(f"viewer.theta(0, {k})"), scene.theta1[k],
                                   atol=1e-9)
        np.testing.assert_allclose(page.evaluate(f"viewer.theta(1, {k})"), scene.theta2[k],
                                   atol=1e-9)


def test_viewer_says_what_is_wrong_with_bad_input(page):
    assert page.evaluate("viewer.load({status: 'optimal'}, 'bad.json')") is False
    text = page.evaluate("document.getElementById('status').textContent")
    assert 'plan has no field "t"' in text
    bad = {"object": {"mass": -1.0}, "trajectory": {"kind": "sinusoid"}}
    assert page.evaluate(f"viewer.postRequest({json.dumps(bad)}, 'bad request')") is False
    text = page.evaluate("document.getElementById('status').textContent")
    assert text.startswith("POST /v1/plans:") and "object" in text
    # the plan shown before is still there and playable
    assert page.evaluate("viewer.samples") == 8001
    errors = [e for e in page.console_errors() if "422" not in e]  # the failed POST's own log
    assert errors == []


def _open_file(page, path: Path) -> None:
    """Choose a file in the page's file input, as a user does (fires its change event)."""
    root = page.send("DOM.getDocument")["root"]["nodeId"]
    node = page.send("DOM.querySelector", nodeId=root, selector="#file")["nodeId"]
    page.send("DOM.setFileInputFiles", nodeId=node, files=[str(path)])


def test_viewer_opens_plan_and_request_files(page, tmp_path):
    """A plan file is shown as it is (its own theta1/theta2 drive the arms when present);
    a request file is planned by the page's POST, whose plan carries them too."""
    from planner.models import dump_plan_json

    request = json.loads((ROOT / "examples" / "paper.json").read_text())
    request["trajectory"].update(duration=0.5, rate=100.0)
    plan = planner.plan(request)
    doc = json.loads(dump_plan_json(plan))
    scene = scene_from_plan(plan)
    doc["theta1"], doc["theta2"] = scene.theta1.tolist(), scene.theta2.tolist()
    (tmp_path / "short_plan.json").write_text(json.dumps(doc))
    _open_file(page, tmp_path / "short_plan.json")
    page.wait_for("viewer.source === 'short_plan.json'")
    assert page.evaluate("viewer.samples") == 51
    assert page.evaluate("viewer.arms") == "from the plan's joint angles"
    np.testing.assert_allclose(page.evaluate("viewer.theta(1, 50)"), scene.theta2[50])
    request["trajectory"]["duration"] = 1.0
    (tmp_path / "request.json").write_text(json.dumps(request))
    _open_file(page, tmp_path / "request.json")
    page.wait_for("viewer.source === 'request.json'")
    assert page.evaluate("viewer.samples") == 101
    # the service's plans carry the arms' joint angles (theta1/theta2) now
    assert page.evaluate("viewer.arms") == "from the plan's joint angles"
    (tmp_path / "notes.json").write_text("not json")
    _open_file(page, tmp_path / "notes.json")
    page.wait_for("document.getElementById('status').textContent.includes('is not JSON')")
    assert page.evaluate("viewer.samples") == 101
    assert [e for e in page.console_errors() if "422" not in e] == []


def test_viewer_is_in_the_openapi_as_html(server):
    with httpx.Client(base_url=server, timeout=10) as client:
        spec = client.get("/openapi.json").json()
        op = spec["paths"]["/viewer"]["get"]
        assert op["operationId"] == "getViewer"
        assert list(op["responses"]["200"]["content"]) == ["text/html"]
        r = client.get("/viewer")
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
        assert "/viewer/viewer.js" in r.text and "http" not in r.text.split("<body>")[1]
        for name, kind in (("viewer.js", "text/javascript"), ("viewer.css", "text/css")):
            r = client.get(f"/viewer/{name}")
            assert r.status_code == 200 and r.headers["content-type"].startswith(kind)
        assert client.get("/viewer/paper-request.json").json()["trajectory"]["period"] == 4.0
        r = client.get("/viewer/secret.txt")
        assert r.status_code == 404 and r.json()["error"]["code"] == "not_found"
        assert not any(p.startswith("/viewer/") for p in spec["paths"])


@pytest.mark.last_in_module  # it takes the module's browser away from /viewer
def test_docs_render_offline_in_headless_chromium(page, server, tmp_path):
    """Swagger UI and ReDoc come from the server itself (CSP forbids any other origin).

    The browser has no network but loopback: a CDN asset would not load.
    """
    docs = http_get(f"{server}/docs", timeout=10).text
    assert "cdn" not in docs and "https://" not in docs
    # the operations were rendered from /openapi.json
    page.open(f"{server}/docs", "document.querySelectorAll('.opblock').length > 0")
    dom = page.dom()
    assert "swagger-ui" in dom and ("createPlan" in dom or "/v1/plans" in dom), dom[-2000:]
    png = page.screenshot(tmp_path / "docs.png")
    assert png.stat().st_size > 20_000  # a rendered page, not a blank one
    page.open(f"{server}/redoc", "document.body.innerText.includes('Allocate contact forces')")
    assert [e for e in page.console_errors() if "422" not in e] == []
    assert all(u.startswith((server, "data:", "blob:", "about:"))
               for u in page.requested_urls()), page.requested_urls()
