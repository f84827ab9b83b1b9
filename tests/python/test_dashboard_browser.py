"""The live dashboard in a real browser (issue 14): headless Chromium driven over the DevTools protocol (cdp.py).

- `orchestrator compare scenarios/paper.toml` feeds a dashboard (--dashboard-endpoint): the page lists both cases,
  the last sample shown for each has seq 499, every number shown equals trajectory.csv to the digits shown (the
  last sample against the row of its time, the final state against the last row), the metrics equal
  summary.json, and the canvases are not blank (pixel statistics of a screenshot);
- killing the controller (the dashboard's only Zenoh peer) mid-run shows the "Zenoh link lost" banner, and a
  controller back on the same port clears it and the next run shows; killing the dashboard's server shows the
  "server lost" banner, and a server back on the same port clears it;
- the sample latency (Zenoh publish to DOM update) and the frame rate are measured (dashboard_measure.py) and
  written, never asserted.

Artefacts, under target/dashboard-test/ (CI keeps them): dashboard.png (the page after the compare, also copied
to docs/img/dashboard.png when VSJ_README_SCREENSHOT=1), pixels.json (the canvases' pixel statistics) and
measurements.json (latency and frame rate). Every process is started here and stopped here by its PID.
"""

import json
import math
import os
import pathlib
import re
import shutil
import subprocess
import time

import pytest

import cdp
import dashboard_measure as measure
from test_examples import ROOT, SCENARIO, Proc, binary, endpoint, free_port, read_csv

ARTEFACTS = ROOT / "target" / "dashboard-test"
RUN = "browser-compare"


@pytest.fixture(scope="module", autouse=True)
def _prerequisites():
    for name in ("orchestrator", "controller-svc", "vsj-dashboard"):
        binary(name)
    if not (ROOT / "target" / "fmu" / "vsj_space_manipulator.fmu").is_file():
        pytest.fail("target/fmu/vsj_space_manipulator.fmu is missing: run `cargo xtask fmu` first", pytrace=False)
    if cdp.chromium_binary() is None:
        pytest.fail("chromium is missing: scripts/setup.sh installs Debian's chromium", pytrace=False)
    ARTEFACTS.mkdir(parents=True, exist_ok=True)


@pytest.fixture(scope="module")
def browser():
    with cdp.Browser() as b:
        yield b


def dashboard(*args, http="127.0.0.1:0"):
    """vsj-dashboard; returns the process and its URL, once it serves."""
    proc = Proc([binary("vsj-dashboard"), "--http", http, *args], "vsj-dashboard")
    proc.wait_for("stdout", measure.READY, timeout=20)
    line = next(l for l in proc.lines["stdout"] if l.startswith(measure.READY))
    return proc, line[len(measure.READY):].strip()


def digits_agree(shown, value):
    """Whether `shown` (a number printed with 6 significant digits) is `value` to those digits."""
    if shown == "-":
        return False
    s = float(shown)
    if value == 0:
        return s == 0
    half_unit = 0.5 * 10 ** (math.floor(math.log10(max(abs(s), abs(value)))) - 5)
    return abs(s - value) <= half_unit * (1 + 1e-9)


def cells(browser, table, attr):
    """{case label: {field: text}} of a readout table."""
    return browser.evaluate(f"""(() => {{
        const out = {{}};
        for (const td of document.querySelectorAll('#{table} td[data-{attr}][data-field]')) {{
            const c = td.getAttribute('data-{attr}');
            (out[c] = out[c] || {{}})[td.dataset.field] = td.textContent;
        }}
        return out; }})()""")


def banner(browser):
    return browser.evaluate("(() => { const b = document.getElementById('banner'); "
                            "return b.hidden ? null : [b.dataset.kind, b.textContent]; })()")


def box(browser, element_id):
    return browser.evaluate(f"(() => {{ const r = document.getElementById('{element_id}').getBoundingClientRect(); "
                            f"return [r.x, r.y + window.scrollY, r.width, r.height]; }})()")


def test_a_compare_is_shown_case_by_case_with_the_numbers_of_its_trajectories(browser, tmp_path):
    zenoh_port = free_port()
    dash, url = dashboard("--listen", endpoint(zenoh_port))
    try:
        browser.navigate(f"{url}#run={RUN}")
        browser.wait_for("document.getElementById('pill-server').textContent === 'server: connected'", 20,
                         "the page connects to the server")
        browser.evaluate("(() => { __vsj.frameMs = []; __vsj.drawMs = []; __vsj.record = true; return true; })()")
        out = tmp_path / "out"
        done = subprocess.run([binary("orchestrator"), "compare", str(SCENARIO), "--run", RUN, "--no-plots",
                               "--dashboard-endpoint", endpoint(zenoh_port), "--out", str(out)],
                              cwd=ROOT, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=180)
        assert done.returncode == 0, done.stderr
        # Both cases, each up to seq 499, both finished.
        seqs = browser.wait_for(
            "(() => { const s = [...document.querySelectorAll('#readout td[data-field=\"seq\"]')]"
            ".map(td => [td.dataset.case, td.textContent]); "
            "const p = [...document.querySelectorAll('#readout td[data-field=\"phase\"]')].map(td => td.textContent); "
            "return s.length === 2 && s.every(x => x[1] === '499') && p.every(x => x === 'finished') "
            "&& document.querySelectorAll('#metrics td[data-case=\"ratio\"]').length === 5 ? s : null; })()",
            30, "both cases shown up to seq 499, finished, with their metrics")
        assert seqs == [["fixed", "499"], ["soft-grasp", "499"]]
        # the run list (from the status, four times a second) lists both cases too
        browser.wait_for(f"(() => {{ const t = document.querySelector('li.run[data-run=\"{RUN}\"] .cases').textContent; "
                         "return t.includes('fixed: 500 samples, last seq 499') "
                         "&& t.includes('soft-grasp: 500 samples, last seq 499'); })()", 10, "the run list")
        browser.evaluate("(() => { __vsj.record = false; return true; })()")
        frames = json.loads(browser.evaluate("JSON.stringify({f: __vsj.frameMs, d: __vsj.drawMs})"))

        last = cells(browser, "readout", "case")
        final = cells(browser, "final", "final")
        summary = json.loads((out / "summary.json").read_text())
        checked = 0
        for case in ("fixed", "soft-grasp"):
            header, rows = read_csv(out / case / "trajectory.csv")
            assert len(rows) == 501
            # the last sample (seq 499) is the state sent at t = 4.99: the CSV's row of that time
            row = rows[499]
            for field, text in last[case].items():
                if field in ("phase", "samples", "seq"):
                    continue
                column = "time" if field == "time" else field
                assert column in header, f"{field} is not a trajectory.csv column"
                value = row[header.index(column)]
                assert digits_agree(text, value), f"{case} {field}: page {text}, trajectory.csv {value!r}"
                checked += 1
            assert last[case]["samples"] == "500 / 500"
            # the final state (t = 5), which only the orchestrator's announcement carries: the last row
            for field, text in final[case].items():
                value = rows[500][header.index(field)]
                assert digits_agree(text, value), f"{case} final {field}: page {text}, trajectory.csv {value!r}"
                checked += 1
            shown = browser.evaluate(f"Object.fromEntries([...document.querySelectorAll('#metrics td[data-case=\"{case}\"]')]"
                                     ".map(td => [td.dataset.metric, td.textContent]))")
            for metric, text in shown.items():
                assert digits_agree(text, summary["cases"][case][metric]), f"{case} {metric}: {text} vs summary.json"
                checked += 1
        ratios = browser.evaluate("Object.fromEntries([...document.querySelectorAll('#metrics td[data-case=\"ratio\"]')]"
                                  ".map(td => [td.dataset.metric, td.textContent]))")
        for metric, text in ratios.items():
            expected = summary["relative"][metric]
            assert (text == "-" and expected is None) or digits_agree(text, expected), f"ratio {metric}: {text}"
        assert checked > 100, checked
        assert browser.evaluate("document.getElementById('bad').dataset.total") == "0"
        # the drawing's tip is the plant's end effector (the announced geometry is right)
        assert float(browser.evaluate("document.getElementById('arm-caption').dataset.tipError")) < 1e-9

        # Not blank: pixel statistics of the screenshot, over each canvas.
        png = browser.screenshot(ARTEFACTS / "dashboard.png")
        # the canvases' boxes in page coordinates (the screenshot is of the whole page)
        boxes = {c: box(browser, c) for c in ("arm", "chart-omega", "chart-qd", "chart-k", "chart-opt")}
        if cdp.env_flag("VSJ_README_SCREENSHOT"):
            shutil.copyfile(ARTEFACTS / "dashboard.png", ROOT / "docs" / "img" / "dashboard.png")
        pixels = cdp.read_png(png)
        stats = {}
        for canvas in ("arm", "chart-omega", "chart-qd", "chart-k", "chart-opt"):
            stats[canvas] = s = cdp.pixel_stats(pixels, boxes[canvas])
            assert s["non_background"] > 0.01 and s["colours"] >= 8, f"{canvas} looks blank: {s}"
        frame_rate = 1000 * len(frames["f"]) / sum(frames["f"]) if frames["f"] else None
        (ARTEFACTS / "pixels.json").write_text(json.dumps(
            {"canvases": stats, "frames_per_s_during_compare": frame_rate,
             "draw_ms_p99_during_compare": measure.percentile(frames["d"], 99)}, indent=2) + "\n")
    finally:
        dash.stop()


def long_scenario(tmp_path, stop_s):
    """The paper's scenario with a later stop, so that a run lasts long enough to be interrupted."""
    text = SCENARIO.read_text()
    text = re.sub(r"(?m)^stop = 5\.0$", f"stop = {stop_s}", text)
    text = text.replace('path = "target/fmu/', f'path = "{ROOT}/target/fmu/')
    path = tmp_path / "long.toml"
    path.write_text(text)
    return path


def shown_seq(browser):
    return browser.evaluate("(() => { const td = document.querySelector('#readout td[data-field=\"seq\"]'); "
                            "return td ? Number(td.textContent) : -1; })()")


def test_lost_links_show_a_banner_and_the_page_recovers(browser, tmp_path):
    ctrl_port, http_port = free_port(), free_port()
    ctrl_args = [binary("controller-svc"), "--listen", endpoint(ctrl_port), "--policy", "fixed"]
    dash_args = ["--connect", endpoint(ctrl_port)]
    controller = Proc(ctrl_args, "controller-svc")
    dash, url = dashboard(*dash_args, http=f"127.0.0.1:{http_port}")
    run = None
    try:
        browser.navigate(f"{url}#run=browser-live")
        browser.wait_for("document.getElementById('pill-zenoh').textContent.includes('link')", 20, "zenoh connected")
        assert banner(browser) is None
        run = Proc([binary("orchestrator"), "run", str(long_scenario(tmp_path, 120.0)), "--controller", "external",
                    "--connect", endpoint(ctrl_port), "--run", "browser-live", "--policy", "fixed", "--no-plots",
                    "--out", str(tmp_path / "live")], "orchestrator")
        browser.wait_for("(() => { const td = document.querySelector('#readout td[data-field=\"seq\"]'); "
                         "return td && Number(td.textContent) > 100; })()", 60, "the run shows live")
        # Kill the Zenoh side mid-run: the controller is the dashboard's only peer.
        before = shown_seq(browser)
        controller.p.kill()
        controller.p.wait(5)
        kind = browser.wait_for("(() => { const b = document.getElementById('banner'); "
                                "return !b.hidden && b.dataset.kind; })()", 10, "the Zenoh banner")
        assert kind == "zenoh", banner(browser)
        assert run.wait(30) != 0, "the run stops with an error when its controller is killed"
        assert before < 12000, "the run was interrupted mid-run"
        # The controller comes back on the same port: the banner goes, and the next run shows.
        controller = Proc(ctrl_args, "controller-svc")
        browser.wait_for("document.getElementById('banner').hidden", 20, "the banner clears")
        done = subprocess.run([binary("orchestrator"), "run", str(SCENARIO), "--controller", "external", "--connect",
                               endpoint(ctrl_port), "--run", "browser-live-2", "--policy", "fixed", "--no-plots",
                               "--out", str(tmp_path / "live-2")], cwd=ROOT, stdin=subprocess.DEVNULL,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        browser.evaluate("(() => { location.hash = 'run=browser-live-2'; return true; })()")
        browser.wait_for("(() => { const td = document.querySelector('#readout td[data-field=\"seq\"]'); "
                         "return td && td.textContent === '499'; })()", 30, "the next run shows")
        # The server goes away: the page says so, and reconnects when it is back on its port.
        dash.stop()
        kind = browser.wait_for("(() => { const b = document.getElementById('banner'); "
                                "return !b.hidden && b.dataset.kind; })()", 10, "the server banner")
        assert kind == "server", banner(browser)
        dash, url = dashboard(*dash_args, http=f"127.0.0.1:{http_port}")
        browser.wait_for("document.getElementById('banner').hidden && "
                         "document.getElementById('pill-server').textContent === 'server: connected'", 20,
                         "the page reconnects to the server")
        assert browser.evaluate("__vsj.reconnects") >= 1
    finally:
        if run is not None:
            run.stop()
        dash.stop()
        controller.stop()


def test_sample_latency_and_frame_rate_are_measured(browser):
    """Measures, prints and writes; asserts only that the measurement happened."""
    zenoh_port = free_port()
    dash, url = dashboard("--listen", endpoint(zenoh_port))
    try:
        result = measure.measure(browser, url, endpoint(zenoh_port), runs=1, rate=100,
                                 duration=float(os.environ.get("VSJ_MEASURE_SECONDS", "4")))
    finally:
        dash.stop()
    (ARTEFACTS / "measurements.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    assert result["publish_to_dom_ms"]["samples"] > 0 and result["frames_per_s"]
