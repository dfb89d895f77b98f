"""`certexplain view`'s server without a browser: the JSON endpoints, the 400s, one dialogue
session (memory) per tab, the ask box answering as `certexplain ask`, the command line
(`--port 0` prints its port, Ctrl-C stops it cleanly, a non-loopback host is warned about)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import urllib.error
import urllib.request

import pytest

import certexplain
from certexplain.dialogue.scenario import load_scenario
from certexplain.dialogue.simulate import simulate
from certexplain.view.model import View
from certexplain.view.server import is_loopback, make_server

from conftest import ROOT, SHIPPED_CONSTRUCTION


@pytest.fixture(scope="module")
def trace(tmp_path_factory):
    env = certexplain.load(SHIPPED_CONSTRUCTION)
    path = tmp_path_factory.mktemp("view") / "forklift.jsonl"
    simulate(env, load_scenario(ROOT / "scenarios" / "forklift_occlusion.toml"), path)
    return path


@pytest.fixture(scope="module")
def server(trace):
    srv = make_server(View(certexplain.load(SHIPPED_CONSTRUCTION), trace), "127.0.0.1", 0)
    thread = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{srv.server_address[1]}"
    srv.shutdown()
    srv.server_close()
    thread.join()


def strict(raw: bytes):
    """JSON as a browser parses it: NaN / Infinity tokens are errors."""
    def refuse(token):
        raise ValueError(f"not JSON: {token}")
    return json.loads(raw, parse_constant=refuse)


def call(url: str, body=None, raw: bytes | None = None, method: str | None = None):
    """(status, JSON) of a request."""
    data = raw if raw is not None else (json.dumps(body).encode() if body is not None else None)
    req = urllib.request.Request(url, data=data, method=method,
                                 headers={"Content-Type": "application/json"} if data is not None else {})
    try:
        with urllib.request.urlopen(req, timeout=300) as r:
            return r.status, strict(r.read())
    except urllib.error.HTTPError as e:
        return e.code, strict(e.read())


def test_the_page_and_the_overview(server, trace):
    with urllib.request.urlopen(server + "/", timeout=60) as r:
        html = r.read().decode()
        assert r.headers["Content-Type"].startswith("text/html")
    assert 'id="ask"' in html and 'id="timeline"' in html and "<script src" not in html
    status, o = call(server + "/api/trace")
    assert status == 200 and o["trace"] == trace.name
    assert [s["behaviour"] for s in o["stretches"]] == ["continue", "slow", "pause", "stop", "manual_follow"]


def test_a_tick_is_explained_by_the_engines(server, trace):
    env = certexplain.load(SHIPPED_CONSTRUCTION)
    rec = certexplain.trace.open_trace(trace, env).at(24.0)
    status, d = call(server + "/api/tick?t=24")
    assert status == 200 and d["behaviour"] == rec["behaviour"] == "stop" and d["t"] == rec["t"]
    assert d["why"]["binding"] == ["proximity"]
    assert d["why"]["text"] == env.why(rec["state"], rec.get("request")).text
    wn = {w["behaviour"]: w for w in d["why_not"]}
    assert set(wn) == set(env.spec.behaviours) - {"stop"}
    assert wn["continue"]["text"] == env.why_not(rec["state"], "continue").text
    assert "proximity" in wn["continue"]["violated"]
    assert {"robot", "human", "occluder"} <= {e["entity"] for e in d["scene"]["entities"]}
    assert d["why"]["margins"]["crew_proximity"] == "Infinity"          # nobody else on site: +inf


@pytest.mark.parametrize("path, status, message", [
    ("/api/tick", 400, "t is required"),
    ("/api/tick?t=soon", 400, "must be a number"),
    ("/api/tick?t=nan", 400, "finite"),
    ("/api/tick?t=99", 400, "outside the trace"),
    ("/api/scene?t=19&target=fly", 400, "fly"),
    ("/api/nothing", 404, "no such page"),
    ("/api/ask", 405, "POST"),
])
def test_bad_requests_get_a_json_error(server, path, status, message):
    code, body = call(server + path)
    assert code == status and message in body["error"]["message"]


@pytest.mark.parametrize("body, message", [
    (b"{not json", "JSON object"),
    (b"[1, 2]", "JSON object"),
    (json.dumps({"question": "why?"}).encode(), "session"),
    (json.dumps({"session": "a", "question": "  "}).encode(), "non-empty"),
    (json.dumps({"session": "a", "question": "why?", "role": "boss"}).encode(), "role 'boss'"),
    (json.dumps({"session": "a", "question": "why?", "t": "17"}).encode(), "t must be a number"),
    (json.dumps({"session": "a", "question": "why?", "t": 500}).encode(), "outside the trace"),
    (b"x" * (70 * 1024), "larger than"),
])
def test_a_bad_question_gets_a_json_400(server, body, message):
    code, out = call(server + "/api/ask", raw=body)
    assert code == 400 and message in out["error"]["message"]


def test_a_request_naming_another_host_is_refused(server):
    """DNS rebinding: a page elsewhere whose name resolves to 127.0.0.1 cannot read the trace."""
    port = server.rsplit(":", 1)[1]
    req = urllib.request.Request(server + "/api/trace", headers={"Host": f"attacker.example:{port}"})
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(req, timeout=60)
    assert e.value.code == 403 and "is not this server" in json.loads(e.value.read())["error"]["message"]
    req = urllib.request.Request(server + "/api/trace", headers={"Host": f"localhost:{port}"})
    with urllib.request.urlopen(req, timeout=60) as r:
        assert r.status == 200


def _cli_ask(trace, at, question, role="worker"):
    r = subprocess.run([sys.executable, "-m", "certexplain", "ask", str(SHIPPED_CONSTRUCTION), "--trace", str(trace),
                        "--at", str(at), question, "--role", role, "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.mark.parametrize("at, question, role", [
    (17, "Why did you stop?", "worker"),
    (23.6, "why did you stop?", "engineer"),
    (19, "what if I step back 1 m?", "worker"),
])
def test_the_ask_box_answers_as_certexplain_ask(server, trace, at, question, role):
    code, a = call(server + "/api/ask", {"session": f"cli-{at}-{role}", "question": question, "role": role, "t": at})
    assert code == 200
    cli = _cli_ask(trace, at, question, role)
    assert a["answer"] == cli["answer"] and a["intent"] == cli["intent"] and a["said"] == question
    assert a["grounding"] == cli["grounding"]


def test_each_tab_keeps_its_own_memory(server):
    """A repeated "why?" goes one level deeper in the tab that asked it, not in another."""
    first = call(server + "/api/ask", {"session": "tab-a", "question": "why did you stop?", "t": 17})[1]
    again = call(server + "/api/ask", {"session": "tab-a", "question": "why?", "t": 17})[1]
    fresh = call(server + "/api/ask", {"session": "tab-b", "question": "why?", "t": 17})[1]
    assert first["level"] == 0 and again["level"] == 1 and fresh["level"] == 0
    assert again["answer"] != first["answer"]


def test_several_tabs_at_once(server):
    results = {}

    def ask(i):
        results[i] = call(server + "/api/ask", {"session": f"par-{i}", "question": "why did you slow down?", "t": 12})

    threads = [threading.Thread(target=ask, args=(i,)) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    answers = {code_a[1]["answer"] for code_a in results.values()}
    assert all(code == 200 for code, _ in results.values()) and len(answers) == 1
    assert "visibility" in answers.pop()


def _serve(*args):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "certexplain", "view", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def test_port_0_prints_the_url_and_ctrl_c_stops_cleanly(trace):
    p = _serve(str(SHIPPED_CONSTRUCTION), str(trace), "--port", "0")
    try:
        line = p.stdout.readline()
        url = line.split(" at ", 1)[1].split()[0]
        assert url.startswith("http://127.0.0.1:") and not url.endswith(":0/")
        with urllib.request.urlopen(url + "api/trace", timeout=120) as r:
            assert json.loads(r.read())["trace"] == trace.name
    finally:
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    assert p.returncode == 0 and "stopped" in out and "Traceback" not in err


def test_port_0_under_json(trace):
    p = _serve(str(SHIPPED_CONSTRUCTION), str(trace), "--port", "0", "--json")
    try:
        info = json.loads(p.stdout.readline())
        assert info["host"] == "127.0.0.1" and info["port"] > 0 and info["url"].endswith(f":{info['port']}/")
    finally:
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=60)
    assert p.returncode == 0


def test_a_host_that_is_not_loopback_is_warned_about(trace):
    """192.0.2.1 (TEST-NET-1) is no address of this machine: the warning, then a clear error."""
    r = subprocess.run([sys.executable, "-m", "certexplain", "view", str(SHIPPED_CONSTRUCTION), str(trace),
                        "--host", "192.0.2.1", "--port", "0"], capture_output=True, text=True, timeout=120)
    assert "is not a loopback address" in r.stderr
    assert r.returncode == 2 and "cannot serve on 192.0.2.1" in r.stderr and "Traceback" not in r.stderr
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("10.0.0.5") and not is_loopback("example.org")


@pytest.mark.parametrize("args, message", [
    (["--port", "70000"], "between 0 and 65535"),
    (["--port", "x"], "invalid int value"),
])
def test_bad_command_lines(trace, args, message):
    r = subprocess.run([sys.executable, "-m", "certexplain", "view", str(SHIPPED_CONSTRUCTION), str(trace), *args],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr


def test_ipv6_loopback(trace):
    view = View(certexplain.load(SHIPPED_CONSTRUCTION), trace)
    try:
        srv = make_server(view, "::1", 0)
    except OSError as e:                      # a machine without IPv6
        pytest.skip(f"no IPv6 loopback here: {e}")
    th = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True)
    th.start()
    try:
        with urllib.request.urlopen(f"http://[::1]:{srv.server_address[1]}/api/trace", timeout=60) as r:
            assert json.loads(r.read())["trace"] == trace.name
    finally:
        srv.shutdown()
        srv.server_close()
        th.join()


def test_a_trace_of_another_envelope_is_refused(trace):
    r = subprocess.run([sys.executable, "-m", "certexplain", "view", str(ROOT / "specs" / "palletizing.toml"),
                        str(trace), "--port", "0"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr and str(trace.name) in r.stderr
