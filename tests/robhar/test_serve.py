"""``robhar serve``: the state model, the HTTP API on loopback (token, SSE, ack), the CLI,
and the page in a real headless Chromium (Debian's, driven by playwright).

One short simulated scene (walking, falling, lying: IF samples through the chain, the
sim source of ``robhar stream``) is made once and replayed, paced faster than real time.
"""

from __future__ import annotations

import json
import shutil
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from robhar.serve import LiveService, LiveState, ServeError, check_bind, is_loopback  # noqa: E402

SCRIPT = "walking:2,falling:1.1,lying:2"  # the fall is at 2.0 to 3.1 s
CHROMIUM = Path("/usr/bin/chromium")
REPO = Path(__file__).resolve().parents[2]
TOKEN = "s3cret-token-for-tests"


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """The sim source's frames of SCRIPT saved as a replayable sequence (floor frame)."""
    from mmwave.io.pointcloud import PointCloudSequence
    from robhar.stream import open_source
    from robhar.weights import load_checkpoint, resolve_weights

    _, meta = load_checkpoint(resolve_weights("sim"))
    frames = list(open_source(f"sim:{SCRIPT}", cfg=meta["radar_cfg"], seed=0))
    pts = [p for _, p, _ in frames]
    offsets = np.concatenate([[0], np.cumsum([len(p) for p in pts])]).astype(np.int64)
    seq = PointCloudSequence(np.concatenate(pts), offsets, np.array([t for t, _, _ in frames]),
                             ("x", "y", "z", "velocity", "snr_db"), None, np.array([lab for *_, lab in frames]),
                             {"frame": np.array("floor")})
    return seq.save(tmp_path_factory.mktemp("serve") / "scene.npz")


def _service(scene, *, token=None, speed=3.0, gate=None, **kw) -> LiveService:
    from robhar.stream import StreamRecognizer, open_source

    rec = StreamRecognizer("sim")
    frames = open_source(f"replay:{scene}", frame=rec.frame, features=rec.meta["features"])
    if gate is not None:
        frames = _gated(frames, gate)
    return LiveService(rec, frames, host="127.0.0.1", port=0, token=token, source=f"replay:{scene.name}",
                       weights="sim", speed=speed, **kw)


def _gated(frames, gate: threading.Event):
    gate.wait(30)
    yield from frames


def _get(url, *, token=None, headers=None, method="GET"):
    h = dict(headers or {})
    if token:
        h["Authorization"] = f"Bearer {token}"
    req = urllib.request.Request(url, headers=h, method=method, data=b"" if method == "POST" else None)
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            body = r.read()
            return r.status, dict(r.headers), body
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def _json(url, **kw):
    status, _, body = _get(url, **kw)
    assert status == 200, (status, body[:300])
    return json.loads(body)


def _sse(url, *, token=None, until, timeout=30.0, opened=None):
    """Messages of the event stream at ``url`` until ``until(messages)`` or ``timeout``
    (``opened``: an Event set once the first message, the state, has arrived)."""
    req = urllib.request.Request(url, headers={"Authorization": f"Bearer {token}"} if token else {})
    msgs, data, end = [], [], time.monotonic() + timeout
    with urllib.request.urlopen(req, timeout=timeout) as r:
        assert r.headers["Content-Type"].startswith("text/event-stream")
        while time.monotonic() < end:
            line = r.readline()
            if not line:
                break
            line = line.decode().rstrip("\n")
            if line.startswith("data: "):
                data.append(line[6:])
            elif line == "" and data:
                msgs.append(json.loads("\n".join(data)))
                data = []
                if opened is not None:
                    opened.set()
                if until(msgs):
                    break
    return msgs


def _wait(pred, timeout=30.0, step=0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(step)
    raise AssertionError("timed out")


# ---- the safety rule ---------------------------------------------------------------------------


def test_a_bind_that_is_not_loopback_needs_a_token(capsys):
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.20")
    check_bind("127.0.0.1", None)
    check_bind("0.0.0.0", TOKEN)  # only checked, nothing is bound
    for host in ("0.0.0.0", "192.168.1.20", "::"):
        for token in (None, ""):
            with pytest.raises(ServeError, match="not a loopback address.*--token"):
                check_bind(host, token)
    from robhar.cli import main

    # refused before the model loads or a port opens: exit 2 with the reason
    assert main(["serve", "--source", "sim:walking:1", "--weights", "sim", "--host", "0.0.0.0"]) == 2
    err = capsys.readouterr().err
    assert "robhar: error:" in err and "--token" in err and "0.0.0.0" in err


def test_the_top_view_draws_the_floor_area_or_the_field_of_view(paper_cfg):
    from mmwave.frames import parse_mounting
    from robhar.serve import display_frame, monitored_area

    assert display_frame("floor", None) == "floor" and display_frame("radar", parse_mounting("robhar")) == "floor"
    assert display_frame("radar", None) == "radar" and display_frame("ros", None) == "radar"
    # the paper's area (DESIGN.md section 5): 3.5 m x 3.5 m from 1.2 m ahead
    a = monitored_area("floor")
    assert a["kind"] == "rect" and a["x"] == [-1.75, 1.75] and a["y"] == [1.2, 4.7]
    # radar frame: the cfg's aoaFovCfg (-90 90) and cfarFovCfg range (0.25 to 12 m) within the chirp's reach
    w = monitored_area("radar", paper_cfg)
    assert w["kind"] == "wedge" and w["az_deg"] == [-90.0, 90.0] and w["r_min"] == 0.25
    assert w["r_max"] == min(12.0, paper_cfg.max_range_m)
    assert monitored_area("radar", None) is None


# ---- the state model ---------------------------------------------------------------------------


def test_state_keys_people_by_track_id_and_keeps_unknown_fields():
    clock = iter(range(1000, 2000)).__next__
    st = LiveState({"classes": ["walking", "falling", "lying"]}, timeline_s=10.0, clock=lambda: float(clock()))
    st.add_event({"type": "window", "t": 0.7, "raw": "walking", "label": "walking", "probs": {"walking": 0.9},
                  "decided_at": 1.8})
    st.add_event({"type": "activity", "t": 0.7, "label": "walking", "previous": None})
    # a second person (multi-person tracking), an event field and an event type nobody knows yet
    st.add_event({"type": "activity", "t": 1.0, "label": "lying", "previous": None, "track_id": 3, "zone": "bed"})
    st.add_event({"type": "track_lost", "t": 2.0, "track_id": 3})
    st.add_event({"type": "activity", "t": 4.0, "label": "falling", "previous": "walking"})
    st.add_event({"type": "fall_alert", "t": 4.0, "confidence": np.float32(0.81), "decided_at": 5.5,
                  "stage": "candidate"})
    # a confirmation stage's verdict on the same fall (same person, same onset) updates that alert
    st.add_event({"type": "fall_alert", "t": 4.0, "confidence": 0.93, "decided_at": 7.0, "stage": "confirmed"})
    st.add_event({"type": "fall_alert", "t": 1.5, "confidence": 0.7, "decided_at": 2.5, "track_id": 3})
    st.set_points(7.0, np.array([[0.1, 2.0, 0.3], [0.2, 2.1, 0.4]]))
    s = st.snapshot()
    json.dumps(s)  # plain JSON values only (the float32 confidence included)
    assert [p["track_id"] for p in s["people"]] == [0, 3]
    p0, p3 = s["people"]
    assert p0["activity"] == "falling" and p0["since"] == 4.0 and p0["probs"] == {"walking": 0.9}
    assert [(g["label"], g["start"], g["end"]) for g in p0["timeline"]] == [("walking", 0.7, 4.0),
                                                                             ("falling", 4.0, None)]
    assert p3["activity"] == "lying"
    a1, a2 = s["alerts"]
    assert (a1["id"], a1["track_id"], a1["t"], a1["confidence"], a1["decided_at"], a1["stage"]) == \
        (1, 0, 4.0, 0.93, 7.0, "confirmed")
    assert (a2["id"], a2["track_id"]) == (2, 3) and s["active_alerts"] == 2
    assert s["now"] == 7.0 and s["points"]["n"] == 2 and s["points"]["y"] == [2.0, 2.1]
    ev = st.events()
    assert [e["seq"] for e in ev] == list(range(1, len(ev) + 1))
    assert next(e for e in ev if e["type"] == "activity" and e.get("track_id") == 3)["zone"] == "bed"
    assert any(e["type"] == "track_lost" for e in ev)
    assert [e["type"] for e in st.events(since=ev[-3]["seq"])] == [e["type"] for e in ev[-2:]]
    assert {e["type"] for e in st.events(types={"fall_alert"})} == {"fall_alert"}
    # acknowledge: once, recorded in the log; unknown ids are None
    a = st.acknowledge(1)
    assert a["acknowledged"] and a["acknowledged_at"] >= 1000
    assert st.acknowledge(1)["acknowledged_at"] == a["acknowledged_at"]
    assert st.acknowledge(99) is None
    assert [e["alert_id"] for e in st.events(types={"alert_ack"})] == [1]
    assert st.snapshot()["active_alerts"] == 1
    # the timeline keeps the last timeline_s seconds (the open segment always)
    st.add_event({"type": "activity", "t": 20.0, "label": "lying", "previous": "falling"})
    assert [g["label"] for g in st.snapshot()["people"][0]["timeline"]] == ["falling", "lying"]
    st.set_points(40.0, np.zeros((0, 3)))
    assert [g["label"] for g in st.snapshot()["people"][0]["timeline"]] == ["lying"]


# ---- the API on loopback -----------------------------------------------------------------------


@pytest.mark.slow
def test_api_token_state_events_stream_and_ack(scene):
    gate = threading.Event()
    with _service(scene, token=TOKEN, gate=gate) as svc:
        base = f"http://127.0.0.1:{svc.port}"
        assert svc.url == f"{base}/?token={TOKEN}"
        # the token on every request: page, assets, API, event stream, ack
        for path in ("/", "/app.js", "/style.css", "/api/state", "/api/events", "/api/stream"):
            assert _get(base + path)[0] == 401, path
            assert _get(base + path, token="wrong")[0] == 401, path
            assert _get(base + path + "?token=wrong")[0] == 401, path
        status, headers, _ = _get(base + "/api/alerts/1/ack", method="POST")
        assert status == 401 and headers["WWW-Authenticate"].startswith("Bearer")
        status, headers, html = _get(f"{base}/?token={TOKEN}")
        assert status == 200 and headers["Content-Type"].startswith("text/html")
        assert f'src="app.js?token={TOKEN}"' in html.decode() and "{{" not in html.decode()
        assert "script-src 'self'" in headers["Content-Security-Policy"]
        assert _get(f"{base}/app.js?token={TOKEN}")[0] == 200
        assert _get(base + "/style.css", token=TOKEN)[0] == 200
        assert _get(base + "/nothing", token=TOKEN)[0] == 404

        s = _json(base + "/api/state", token=TOKEN)
        assert {"status", "now", "seq", "info", "people", "alerts", "active_alerts", "points", "timeline_s"} <= set(s)
        assert s["info"]["classes"] == ["walking", "falling", "standing", "rising", "lying"]
        assert s["info"]["frame"] == "floor" and s["info"]["area"]["kind"] == "rect"
        assert s["info"]["area"]["x"] == [-1.75, 1.75] and s["info"]["area"]["y"] == [1.2, 4.7]
        assert s["people"] == [] and s["alerts"] == []

        # the event stream delivers what happens after it opened
        gate.set()
        msgs = _sse(f"{base}/api/stream?token={TOKEN}",
                    until=lambda m: any(x["type"] == "fall_alert" for x in m)
                    and any(x["type"] == "points" for x in m))
        types = [m["type"] for m in msgs]
        assert types[0] == "state" and "fall_alert" in types and "points" in types and "window" in types
        acts = [m["label"] for m in msgs if m["type"] == "activity"]
        assert acts[:2] == ["walking", "falling"]
        seqs = [m["seq"] for m in msgs if "seq" in m and m["type"] != "state"]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        alert = next(m for m in msgs if m["type"] == "fall_alert")
        assert 2.0 <= alert["t"] <= 4.0 and alert["confidence"] > 0.5 and alert["decided_at"] >= alert["t"]
        pts = next(m for m in msgs if m["type"] == "points")
        assert pts["n"] == len(pts["x"]) == len(pts["y"]) > 0
        assert all(-4 < x < 4 for x in pts["x"]) and all(0 < y < 7 for y in pts["y"])  # the room, floor frame

        # the log: ?since= and ?type=
        ev = _json(base + "/api/events", token=TOKEN)
        assert [e["seq"] for e in ev] == sorted(e["seq"] for e in ev)
        later = _json(f"{base}/api/events?since={ev[2]['seq']}", token=TOKEN)
        assert later[0]["seq"] == ev[3]["seq"]
        falls = _json(f"{base}/api/events?type=fall_alert&token={TOKEN}")
        assert [e["type"] for e in falls] == ["fall_alert"]
        assert _get(base + "/api/events?since=x", token=TOKEN)[0] == 400

        # acknowledge: checked, recorded, seen by every event stream
        s = _json(base + "/api/state", token=TOKEN)
        (a,) = s["alerts"]
        assert not a["acknowledged"] and s["active_alerts"] == 1 and a["confidence"] == alert["confidence"]
        assert _get(f"{base}/api/alerts/{a['id']}/ack", token=TOKEN)[0] == 405  # GET
        assert _get(f"{base}/api/alerts/99/ack", token=TOKEN, method="POST")[0] == 404
        assert _get(f"{base}/api/alerts/x/ack", token=TOKEN, method="POST")[0] == 400
        assert _get(f"{base}/api/alerts/{a['id']}/ack", token=TOKEN, method="POST",
                    headers={"Origin": "http://evil.example"})[0] == 403
        got, opened = [], threading.Event()
        reader = threading.Thread(target=lambda: got.extend(_sse(
            f"{base}/api/stream", token=TOKEN, opened=opened,
            until=lambda m: any(x["type"] == "alert_ack" for x in m))))
        reader.start()
        assert opened.wait(15)
        status, _, body = _get(f"{base}/api/alerts/{a['id']}/ack", token=TOKEN, method="POST",
                               headers={"Origin": base})
        assert status == 200 and json.loads(body)["acknowledged"]
        reader.join(15)
        assert any(m["type"] == "alert_ack" and m["alert_id"] == a["id"] for m in got)
        s = _json(base + "/api/state", token=TOKEN)
        assert s["alerts"][0]["acknowledged"] and s["active_alerts"] == 0
        # the scene goes on to lying; the server keeps serving the final state
        _wait(lambda: _json(base + "/api/state", token=TOKEN)["status"] == "ended")
        s = _json(base + "/api/state", token=TOKEN)
        assert s["people"][0]["activity"] == "lying"
        assert [g["label"] for g in s["people"][0]["timeline"]] == ["walking", "falling", "lying"]


@pytest.mark.slow
def test_without_a_token_only_loopback_host_names_are_answered(scene):
    with _service(scene, speed=0) as svc:
        base = f"http://127.0.0.1:{svc.port}"
        assert svc.url == base + "/"
        assert _get(base + "/api/state")[0] == 200
        assert _get(f"http://localhost:{svc.port}/api/state")[0] == 200
        # a DNS-rebinding page: the browser sends the attacker's host name
        assert _get(base + "/api/state", headers={"Host": f"evil.example:{svc.port}"})[0] == 403
        assert _get(base + "/", headers={"Host": "evil.example"})[0] == 403


@pytest.mark.slow
def test_serve_cli_on_a_replay_until_the_end(scene, capsys):
    from robhar.cli import main

    assert main(["serve", "--source", f"replay:{scene}", "--weights", "sim", "--port", "0", "--speed", "0",
                 "--exit-at-end"]) == 0
    out = capsys.readouterr().out
    assert "serving the page at http://127.0.0.1:" in out
    assert "stopped: source ended, 1 fall alert(s), 1 not acknowledged" in out


# ---- the page in a real browser ------------------------------------------------------------------

_SEEN = """
window.__seen = [];
sessionStorage.setItem("loads", String(Number(sessionStorage.getItem("loads") || 0) + 1));
new MutationObserver(() => {
  for (const e of document.querySelectorAll('[data-testid=activity]')) {
    const t = e.textContent;
    if (window.__seen[window.__seen.length - 1] !== t) window.__seen.push(t);
  }
}).observe(document, {subtree: true, childList: true, characterData: true});
"""


def _browser():
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is absent (Debian's chromium package; `make test` installs it)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is absent (the dev extra)")
    return sync_api


@pytest.mark.slow
def test_the_page_in_headless_chromium(scene, tmp_path):
    sync_api = _browser()
    gate = threading.Event()
    with _service(scene, speed=2.0, gate=gate) as svc, sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=[
            "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync"])
        try:
            phone = browser.new_context(viewport={"width": 375, "height": 812}, device_scale_factor=1)
            page = phone.new_page()
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.add_init_script(_SEEN)
            page.goto(svc.url)
            other = browser.new_page()  # a second open page, e.g. a relative's
            other.goto(svc.url)
            page.wait_for_selector("#conn[data-state=live]", timeout=15000)
            assert page.locator("#alert-banner").is_hidden()
            gate.set()  # the scene starts only now: everything after this arrives without a reload
            page.wait_for_selector("[data-testid=alert-banner]", state="visible", timeout=30000)
            banner = page.locator("[data-testid=alert-banner]").inner_text()
            assert "Fall detected" in banner and "confidence" in banner
            # (polled from here: the page's CSP forbids the eval that wait_for_function needs)
            _wait(lambda: "Lying" in page.evaluate("window.__seen"), timeout=30)
            seen = page.evaluate("window.__seen")
            assert seen[0] == "Walking" and "Falling" in seen and seen[-1] == "Lying", seen
            assert page.evaluate("sessionStorage.getItem('loads')") == "1"  # never reloaded
            caption = page.inner_text("#cloud-caption")
            assert " points at " in caption and not caption.startswith("0 points"), caption
            # the layout fits the phone's width: nothing wider than the screen
            assert page.evaluate("document.documentElement.scrollWidth") <= 375
            other.wait_for_selector("[data-testid=alert-banner]", state="visible", timeout=15000)
            shots = [tmp_path / "serve.png", REPO / "test-artifacts" / "serve.png"]
            shots[1].parent.mkdir(exist_ok=True)
            page.screenshot(path=str(shots[0]), full_page=True)
            shutil.copyfile(shots[0], shots[1])
            assert shots[1].read_bytes()[:4] == b"\x89PNG"
            # acknowledge: the banner goes, on this page and on the other one, by the event stream
            page.click("[data-testid=ack-button]")
            page.wait_for_selector("[data-testid=alert-banner]", state="hidden", timeout=10000)
            other.wait_for_selector("[data-testid=alert-banner]", state="hidden", timeout=10000)
            assert "acknowledged" in page.inner_text("#alerts")
            state = svc.state.snapshot()
            assert state["alerts"][0]["acknowledged"] and state["active_alerts"] == 0
            page.screenshot(path=str(tmp_path / "serve-acknowledged.png"), full_page=True)
            assert not errors, errors
        finally:
            browser.close()
