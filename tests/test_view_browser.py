"""`certexplain view` in a real browser: Debian's headless Chromium driven by Playwright (never
`playwright install`: the browser is /usr/bin/chromium). The page loads at tablet size without
horizontal scrolling, is usable from the keyboard, shows one timeline entry per decision change,
explains a clicked stop, answers as `certexplain ask`, draws every member on the map where the
model puts it (pixels of its colour), and the static file works without the server."""
from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import tempfile
import threading

import pytest

CHROMIUM = "/usr/bin/chromium"
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not os.path.exists(CHROMIUM),
                                 reason="needs Debian's chromium at /usr/bin/chromium (apt-get install chromium)")]
playwright = pytest.importorskip("playwright.sync_api", reason="needs the playwright package (pip install playwright)")

import certexplain  # noqa: E402
from certexplain.dialogue.scenario import load_scenario  # noqa: E402
from certexplain.dialogue.simulate import simulate  # noqa: E402
from certexplain.trace import open_trace  # noqa: E402
from certexplain.view.model import View  # noqa: E402
from certexplain.view.scene import scene  # noqa: E402
from certexplain.view.server import make_server  # noqa: E402

from conftest import ROOT, SHIPPED_CONSTRUCTION, SPECS  # noqa: E402

CROWD = SPECS / "construction-crowd.toml"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
TABLET = {"width": 768, "height": 1024}


def _trace(tmp_path_factory, spec, scenario, name):
    env = certexplain.load(spec)
    path = tmp_path_factory.mktemp("view") / name
    simulate(env, load_scenario(ROOT / "scenarios" / scenario), path)
    return env, path


@pytest.fixture(scope="module")
def forklift(tmp_path_factory):
    return _trace(tmp_path_factory, SHIPPED_CONSTRUCTION, "forklift_occlusion.toml", "forklift.jsonl")


@pytest.fixture(scope="module")
def crowd(tmp_path_factory):
    return _trace(tmp_path_factory, CROWD, "crowded_site.toml", "crowd.jsonl")


def _serving(env, path):
    srv = make_server(View(env, path), "127.0.0.1", 0)
    th = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True)
    th.start()
    return srv, th, f"http://127.0.0.1:{srv.server_address[1]}/"


@pytest.fixture(scope="module")
def served(forklift, crowd):
    both = {name: _serving(*tr) for name, tr in (("forklift", forklift), ("crowd", crowd))}
    yield {name: url for name, (_, _, url) in both.items()}
    for srv, th, _ in both.values():
        srv.shutdown()
        srv.server_close()
        th.join()


@pytest.fixture(scope="module")
def browser():
    with playwright.sync_playwright() as p, tempfile.TemporaryDirectory(prefix="certexplain-chromium-") as profile:
        ctx = p.chromium.launch_persistent_context(profile, executable_path=CHROMIUM, args=ARGS, headless=True,
                                                   viewport=TABLET, device_scale_factor=1)
        ctx.set_default_timeout(180_000)        # a shared, loaded machine: waits are generous, never asserted
        yield ctx
        ctx.close()


@pytest.fixture
def page(browser):
    pg = browser.new_page()
    pg.errors = []
    pg.on("pageerror", lambda e: pg.errors.append(str(e)))
    yield pg
    assert pg.errors == []
    pg.close()


def _open(page, url):
    page.goto(url)
    page.wait_for_selector("#why[data-t]")          # the last stretch is shown on load


def _changes(path) -> list[dict]:
    """Each behaviour change of the trace, read from the file by hand."""
    out = []
    with open(path) as f:
        for line in f.read().splitlines()[1:]:
            r = json.loads(line)
            if not out or r["behaviour"] != out[-1]["behaviour"]:
                out.append(r)
    return out


def _show(page, behaviour):
    page.click(f'#timeline button[data-behaviour="{behaviour}"]')
    page.wait_for_function(f"document.querySelector('#why').getAttribute('data-behaviour') === '{behaviour}'")


@pytest.mark.parametrize("which", ["forklift", "crowd"])
def test_the_timeline_has_one_entry_per_decision_change(served, forklift, crowd, page, which):
    _open(page, served[which])
    path = {"forklift": forklift, "crowd": crowd}[which][1]
    entries = page.eval_on_selector_all("#timeline [data-behaviour]", """els => els.map(e => [
        e.getAttribute('data-behaviour'), parseFloat(e.getAttribute('data-t-start')), e.getAttribute('data-binding')])""")
    assert entries == [[r["behaviour"], r["t"], " ".join(r["binding"])] for r in _changes(path)]
    assert page.evaluate("document.documentElement.scrollWidth <= window.innerWidth")   # tablet: no sideways scroll


def test_click_a_stop_and_read_its_binding_constraint(served, forklift, page):
    _open(page, served["forklift"])
    _show(page, "stop")
    stop = next(r for r in _changes(forklift[1]) if r["behaviour"] == "stop")
    assert page.get_attribute("#why", "data-t") == str(stop["t"])
    assert page.get_attribute("#why", "data-binding") == "proximity"
    assert page.inner_text("#why .binding") == "proximity"
    env = forklift[0]
    rec = open_trace(forklift[1], env).at(stop["t"])
    assert page.inner_text("#why .why-text") == env.why(rec["state"], rec.get("request")).text
    assert page.inner_text('#why .why-not li[data-behaviour="continue"]') == env.why_not(rec["state"], "continue").text


def test_tab_order_and_keys(served, page):
    """Tab walks the timeline in time order, then the time field, then the ask box; Enter on a
    stretch explains it, the arrow keys move along the timeline."""
    _open(page, served["forklift"])
    n = page.locator("#timeline button").count()
    seen = []
    for _ in range(n + 5):
        page.keyboard.press("Tab")
        seen.append(page.evaluate("""(() => { const e = document.activeElement;
            return e.id || (e.getAttribute('data-behaviour') + '@' + e.getAttribute('data-t-start')); })()"""))
    stretches = page.eval_on_selector_all("#timeline button", "els => els.map(e => e.getAttribute('data-behaviour') + '@' + e.getAttribute('data-t-start'))")
    assert seen == stretches + ["at", "at-go", "ask", "role", "ask-go"]
    page.focus('#timeline button[data-behaviour="slow"]')
    page.keyboard.press("Enter")
    page.wait_for_function("document.querySelector('#why').getAttribute('data-behaviour') === 'slow'")
    page.keyboard.press("ArrowRight")
    page.wait_for_function("document.querySelector('#why').getAttribute('data-behaviour') === 'pause'")
    assert page.evaluate("document.activeElement.getAttribute('data-behaviour')") == "pause"
    page.focus("#at")
    page.keyboard.press("Control+A")
    page.keyboard.type("24")
    page.keyboard.press("Enter")
    page.wait_for_function("document.querySelector('#why').getAttribute('data-behaviour') === 'stop'")


def test_a_click_on_the_margins_shows_that_tick(served, forklift, page):
    """The plot spans the trace from x = 190 to 990 of its 1000-wide view box."""
    _open(page, served["forklift"])
    box = page.locator("#margins").bounding_box()
    span = page.evaluate("JSON.parse(document.getElementById('certexplain-data').textContent).overview.span")
    t = 19.0
    x = box["x"] + (190 + (t - span[0]) / (span[1] - span[0]) * 800) / 1000 * box["width"]
    page.mouse.click(x, box["y"] + box["height"] / 2)
    page.wait_for_function("document.querySelector('#why').getAttribute('data-behaviour') === 'pause'")
    shown = float(page.get_attribute("#why", "data-t"))
    env, path = forklift
    assert shown == open_trace(path, env).at(float(page.input_value("#at")))["t"]
    assert abs(shown - t) < 0.2                       # within a pixel or two of the click


def _cli_ask(spec, trace, at, question):
    r = subprocess.run([sys.executable, "-m", "certexplain", "ask", str(spec), "--trace", str(trace), "--at", str(at),
                        question], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return r.stdout.rstrip("\n")


def _ask(page, question, n):
    page.fill("#ask", question)
    page.press("#ask", "Enter")
    page.wait_for_function(f"document.querySelectorAll('#answers > li:not([aria-busy])').length === {n}")
    item = page.locator("#answers > li").nth(n - 1)
    return item.locator(".question").inner_text(), item.locator(".answer").inner_text()


def test_type_a_question_and_read_certexplain_asks_answer(served, crowd, forklift, page):
    _open(page, served["crowd"])
    _show(page, "stop")
    t = float(page.get_attribute("#why", "data-t"))
    said, answer = _ask(page, "why did you stop for her?", 1)
    assert said == "why did you stop for her?"
    assert answer == _cli_ask(CROWD, crowd[1], t, "why did you stop for her?")
    _open(page, served["forklift"])
    _show(page, "pause")
    t = float(page.get_attribute("#why", "data-t"))
    assert _ask(page, "Why did you stop?", 1)[1] == _cli_ask(SHIPPED_CONSTRUCTION, forklift[1], t, "Why did you stop?")


def test_each_tab_has_its_own_conversation(served, browser):
    a, b = browser.new_page(), browser.new_page()
    try:
        for pg in (a, b):
            _open(pg, served["forklift"])
            _show(pg, "pause")
        first = _ask(a, "why did you stop?", 1)[1]
        deeper = _ask(a, "why?", 2)[1]
        other = _ask(b, "why did you stop?", 1)[1]
        assert deeper != first and other == first
    finally:
        a.close()
        b.close()


def _pixel(png: bytes, x: float, y: float):
    import matplotlib.image as mpimg
    img = mpimg.imread(io.BytesIO(png), format="png")
    return tuple(int(round(c * 255)) for c in img[int(y), int(x)][:3])


def _rgb(hex_colour: str):
    return tuple(int(hex_colour[i:i + 2], 16) for i in (1, 3, 5))


def test_the_map_draws_every_member_where_the_model_puts_it(served, crowd, page, tmp_path):
    env, path = crowd
    _open(page, served["crowd"])
    _show(page, "stop")
    t = float(page.get_attribute("#why", "data-t"))
    model = scene(env, open_trace(path, env).at(t))
    members = [e for e in model.entities if e.kind == "member"]
    assert {e.entity for e in members} == {"workers[ana]", "workers[ben]", "workers[cai]", "forklifts[f1]"}
    drawn = page.eval_on_selector_all("#map [data-entity]", "els => els.map(e => e.getAttribute('data-entity'))")
    r = subprocess.run([sys.executable, "-m", "certexplain", "plot", str(path), "--out", str(tmp_path / "m.png"),
                        "--spec", str(CROWD), "--at", str(t), "--map", "--json"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert drawn == json.loads(r.stdout)["entities"] == model.names()      # plot and view: the same entities
    page.locator("#map").scroll_into_view_if_needed()
    box = page.locator("#map").bounding_box()
    shot = page.screenshot()
    x0, x1, y0, y1 = model.bounds
    for e in members:
        marker = page.locator(f'#map [data-entity="{e.entity}"] .marker').bounding_box()
        cx, cy = marker["x"] + marker["width"] / 2, marker["y"] + marker["height"] / 2
        # where the model puts it, in screen pixels
        ex = box["x"] + (e.x - x0) / (x1 - x0) * box["width"]
        ey = box["y"] + (y1 - e.y) / (y1 - y0) * box["height"]
        assert abs(cx - ex) < 2 and abs(cy - ey) < 2, e.entity
        assert _pixel(shot, cx, cy) == _rgb(e.colour), e.entity


def test_a_what_if_is_drawn_on_the_map(served, page):
    _open(page, served["crowd"])
    _show(page, "stop")
    _ask(page, "what if she steps back?", 1)
    page.wait_for_selector('#map [data-entity="what-if:workers[ana]"]')
    assert page.locator('#map [data-entity="workers[ana]"]').count() == 1


def test_the_static_page_works_without_the_server(forklift, browser, tmp_path):
    env, path = forklift
    out = tmp_path / "incident.html"
    r = subprocess.run([sys.executable, "-m", "certexplain", "view", str(SHIPPED_CONSTRUCTION), str(path),
                        "--static", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    pg = browser.new_page()
    urls, errors = [], []
    pg.on("request", lambda req: urls.append(req.url))
    pg.on("pageerror", lambda e: errors.append(str(e)))
    try:
        pg.goto(out.as_uri())
        pg.wait_for_selector("#why[data-t]")
        assert pg.locator("#ask").count() == 0
        _show(pg, "stop")
        assert pg.get_attribute("#why", "data-binding") == "proximity"
        assert {"robot", "human", "occluder"} <= set(pg.eval_on_selector_all(
            "#map [data-entity]", "els => els.map(e => e.getAttribute('data-entity'))"))
        assert pg.locator("#timeline [data-behaviour]").count() == len(_changes(path))
        assert pg.evaluate("document.documentElement.scrollWidth <= window.innerWidth")
        assert urls == [out.as_uri()] and errors == []            # nothing fetched but the file itself
    finally:
        pg.close()
