"""The live dashboard in a real browser (issue 14): headless Chromium driven over the DevTools protocol (cdp.py).

- `orchestrator compare scenarios/paper.toml` feeds a dashboard (--dashboard-endpoint): the page lists both cases,
  the last sample shown for each has seq 499, every number shown equals trajectory.csv to the digits shown (the
  last sample against the row of its time, the final state against the last row), the metrics equal
  summary.json, and the canvases are not blank (pixel statistics of a screenshot);
- killing the controller mid-run (and so the run, whose orchestrator is the dashboard's other peer) shows the "Zenoh link lost" banner, and a
  controller back on the same port clears it and the next run shows; killing the dashboard's server shows the
  "server lost" banner, and a server back on the same port clears it;
- a run with [sensing] on shows the deflections true (the orchestrator's vsj/RUN/truth), measured (telemetry) and
  estimated (vsj/RUN/estimate), and the estimator's panel: every value the page holds equals trajectory.csv (true)
  or what a Zenoh session of this test heard from the controller itself (measured, estimated, the guard); in the
  paper's scenario (ideal sensing) the page says that the true series is absent;
- the README's topology "watch the runs of a controller that listens there" (controller-svc --listen E,
  vsj-dashboard --connect E, orchestrator run --controller external --connect E) shows the orchestrator's
  announcements: the case under its name, finished, its metrics equal to summary.json, its final state and geometry;
- the sample latency (Zenoh publish to DOM update) and the frame rate are measured (dashboard_measure.py) and
  written, never asserted.

Artefacts, under target/dashboard-test/ (CI keeps them): dashboard.png (the page after the compare, also copied
to docs/img/dashboard.png when VSJ_README_SCREENSHOT=1), pixels.json (the canvases' pixel statistics) and
measurements.json (latency and frame rate), dashboard-sensing.png (the page after the run with sensing on). Every
process is started here and stopped here by its PID.
"""

import json
import math
import os
import pathlib
import re
import shutil
import subprocess
import threading
import time

import pytest

import cdp
import dashboard_measure as measure
from test_examples import ROOT, SCENARIO, Proc, binary, endpoint, free_port, read_csv
import vsj_wire as wire  # noqa: E402  (examples/, on the path through test_examples)
import zenoh  # noqa: E402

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
        # ideal sensing: no truth is published, and the deflection chart says so; it draws what it has
        note = browser.evaluate("(() => { const n = document.getElementById('deflection-note'); "
                                "return [n.dataset.absent, n.textContent]; })()")
        assert "true" in note[0].split() and "absent: true" in note[1], note
        for joint in (1, 2):
            drawn = deflection_series(browser, joint)
            assert drawn.get("measured") == 500 and "true" not in drawn, drawn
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


def deflection_series(browser, joint):
    """{series: points drawn} of joint `joint`'s deflection chart, as the page records it."""
    text = browser.evaluate(f"document.getElementById('deflection-{joint}').dataset.series || ''")
    return {k: int(v) for k, v in (item.split(":") for item in text.split())}


SENSING_RUN = "browser-sensing"
# Noise, calibration offsets and quantisation on the encoders (as in benchmarks/held-out.toml, with offsets on
# the link encoders for the estimator to learn), and the step messages in JSON, which this test reads.
SENSING = """
[sensing]
noise = { q = 1e-4, qd = 5e-3, theta_d = 2e-4, theta_d_dot = 0.05, base_omega = 1e-4 }
offset = { q = [2e-3, -1e-3] }
quantum = { q = 4.8e-5, theta_d = 3.8e-4 }
"""


def sensing_scenario(tmp_path):
    text = SCENARIO.read_text().replace('path = "../target/fmu/', f'path = "{ROOT}/target/fmu/')
    assert "[controller]\n" in text
    text = text.replace("[controller]\n", '[controller]\nencoding = "json"\n', 1) + SENSING
    path = tmp_path / "sensing.toml"
    path.write_text(text)
    return path


def test_a_run_with_sensing_shows_true_measured_and_estimated_deflections(browser, tmp_path):
    zenoh_port, heard_port = free_port(), free_port()
    dash, url = dashboard("--listen", endpoint(zenoh_port))
    # This test's own Zenoh session hears the run first hand: the orchestrator connects to it (--connect), and so
    # does the controller the orchestrator spawns, through a wrapper that records its PID.
    started = tmp_path / "controller-pids"
    wrapper = tmp_path / "controller-svc"
    wrapper.write_text(f"#!/bin/sh\necho $$ >> '{started}'\n"
                       f"exec '{binary('controller-svc')}' \"$@\" --connect {endpoint(heard_port)}\n")
    wrapper.chmod(0o755)
    session = zenoh.open(wire.loopback_config(zenoh, [endpoint(heard_port)], []))
    heard = {"telemetry": {}, "estimate": {}, "truth": {}}
    lock = threading.Lock()

    def keeper(topic):
        def keep(sample):
            m = json.loads(sample.payload.to_bytes())
            with lock:
                heard[topic][m["seq"]] = m
        return keep

    subscribers = [session.declare_subscriber(f"vsj/{SENSING_RUN}/{topic}", keeper(topic)) for topic in heard]
    try:
        browser.navigate(f"{url}#run={SENSING_RUN}")
        browser.wait_for("document.getElementById('pill-server').textContent === 'server: connected'", 20,
                         "the page connects to the server")
        out = tmp_path / "out"
        done = subprocess.run([binary("orchestrator"), "run", str(sensing_scenario(tmp_path)), "--policy", "soft-grasp",
                               "--run", SENSING_RUN, "--no-plots", "--dashboard-endpoint", endpoint(zenoh_port),
                               "--connect", endpoint(heard_port), "--out", str(out)],
                              cwd=ROOT, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=180,
                              env=dict(os.environ, VSJ_CONTROLLER_SVC=str(wrapper)))
        assert done.returncode == 0, done.stderr
        browser.wait_for(
            "(() => { const td = document.querySelector('#readout td[data-field=\"seq\"]'); "
            "const p = document.querySelector('#readout td[data-field=\"phase\"]'); "
            "const s = ['deflection-1', 'deflection-2'].map(id => (document.getElementById(id) || {dataset: {}}).dataset.series || ''); "
            "return td && td.textContent === '499' && p.textContent === 'finished' "
            "&& s.every(x => x.includes('true:500') && x.includes('measured:500') && x.includes('estimated:500')); })()",
            30, "the run shown up to seq 499 with its three deflection series")
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and any(len(heard[t]) < 500 for t in heard):
            time.sleep(0.05)
        with lock:
            assert all(sorted(heard[t]) == list(range(500)) for t in heard), {t: len(heard[t]) for t in heard}
        header, rows = read_csv(out / "trajectory.csv")

        # Every point the page holds: true = trajectory.csv's, measured and estimated = the controller's own.
        held = browser.evaluate("""(() => { const c = view.cases[view.cases.length - 1]; return {
            truth: c.truth.rows.map(r => [r.seq, r.t, r.state.deflection]),
            measured: c.tel.rows.map(r => [r.seq, r.state.deflection]),
            estimated: c.est.rows.map(r => [r.seq, r.deflection, r.var_deflection]) }; })()""")
        assert [r[0] for r in held["truth"]] == list(range(500))
        columns = [header.index(f"deflection[{i + 1}]") for i in range(2)]
        for seq, t, deflection in held["truth"]:
            assert t == rows[seq][header.index("time")]
            assert deflection == [rows[seq][c] for c in columns], f"seq {seq}: page {deflection}, trajectory.csv"
        assert [[s, d] for s, d in held["measured"]] == [[s, heard["telemetry"][s]["state"]["deflection"]] for s in range(500)]
        assert [[s, d, v] for s, d, v in held["estimated"]] == [
            [s, heard["estimate"][s]["deflection"], heard["estimate"][s]["var_deflection"]] for s in range(500)]
        # sensing on: what the controller measured is not the truth
        for i in range(2):
            differ = sum(m[1][i] != rows[m[0]][columns[i]] for m in held["measured"])
            assert differ > 450, f"joint {i + 1}: measured equals the truth at {500 - differ} of 500 steps"
        # the orchestrator published the truth it recorded, and the dashboard drew that
        assert [heard["truth"][s]["state"]["deflection"] for s in range(500)] == [r[2] for r in held["truth"]]

        # The readout at the last sample, to the digits shown.
        readout = browser.evaluate("Object.fromEntries([...document.querySelectorAll('#deflection-readout td[data-series]')]"
                                   ".map(td => [td.dataset.field + ' ' + td.dataset.series, td.textContent]))")
        assert browser.evaluate("document.getElementById('deflection-seq').textContent") == "499"
        last_est, last_tel = heard["estimate"][499], heard["telemetry"][499]
        for i in range(2):
            name = f"deflection[{i + 1}]"
            truth = rows[499][columns[i]]
            expected = {"true": truth, "measured": last_tel["state"]["deflection"][i],
                        "estimated": last_est["deflection"][i],
                        "estimated − true": last_est["deflection"][i] - truth,
                        "measured − true": last_tel["state"]["deflection"][i] - truth}
            if last_est["var_deflection"][i] > 0:
                expected["±2σ"] = 2 * math.sqrt(last_est["var_deflection"][i])
            for series, value in expected.items():
                text = readout[f"{name} {series}"]
                assert digits_agree(text, value), f"{name} {series}: page {text}, expected {value!r}"

        # The estimator's panel: the last estimate as the controller published it.
        panel = browser.evaluate("Object.fromEntries([...document.querySelectorAll('#estimate td[data-field]')]"
                                 ".map(td => [td.dataset.field, td.textContent]))")
        yes = lambda b: "yes" if b else "no"  # noqa: E731
        assert panel["seq"] == "499"
        assert panel["source"] == last_est["source"]
        assert (panel["guard_armed"], panel["guard_tripped"]) == (yes(last_est["guard_armed"]), yes(last_est["guard_tripped"]))
        for field in ("guard_trips", "guard_vetoes", "fallbacks"):
            assert panel[field] == str(last_est[field]), field
        numbers = {"energy": last_est["energy"], "gyro_bias": last_est["gyro_bias"], "nis": last_est["nis"]}
        if last_est["guard_armed"]:
            numbers["energy_cap"] = last_est["energy_cap"]
        for i in range(2):
            numbers[f"offset_q[{i + 1}]"] = last_est["offset_q"][i]
        for field, value in numbers.items():
            assert digits_agree(panel[field], value), f"{field}: page {panel[field]}, controller {value!r}"
        # The band is drawn where the estimate has a variance, and the note names nothing absent then.
        banded = sum(any(v > 0 for v in heard["estimate"][s]["var_deflection"]) for s in range(500))
        note = browser.evaluate("document.getElementById('deflection-note').dataset.absent")
        assert note == ("" if banded else "band"), (note, banded)
        for joint in (1, 2):
            drawn = deflection_series(browser, joint)
            assert drawn.get("band", 0) == sum(heard["estimate"][s]["var_deflection"][joint - 1] > 0 for s in range(500))

        png = browser.screenshot(ARTEFACTS / "dashboard-sensing.png")
        pixels = cdp.read_png(png)
        for canvas in ("chart-deflection-1", "chart-deflection-2"):
            s = cdp.pixel_stats(pixels, box(browser, canvas))
            assert s["non_background"] > 0.01 and s["colours"] >= 8, f"{canvas} looks blank: {s}"
        # What the new drawing costs beside the old, on the same data: each part of a frame run 30 times (measured,
        # not asserted).
        cost = browser.evaluate("""(() => {
            const parts = {drawArm, drawCharts, drawDeflection, renderEstimate, renderReadout};
            const out = {};
            for (const [name, f] of Object.entries(parts)) {
                const ms = [];
                for (let i = 0; i < 30; i++) { const t0 = performance.now(); f(); ms.push(performance.now() - t0); }
                ms.sort((a, b) => a - b);
                out[name] = {p50: ms[15], max: ms[29]};
            }
            return out; })()""")
        (ARTEFACTS / "sensing.json").write_text(json.dumps(
            {"source": last_est["source"], "banded_steps": banded, "guard_trips": last_est["guard_trips"],
             "guard_vetoes": last_est["guard_vetoes"], "offset_q": last_est["offset_q"],
             "deflection_series": {j: deflection_series(browser, j) for j in (1, 2)},
             "draw_ms_500_samples": cost}, indent=2) + "\n")
    finally:
        for subscriber in subscribers:
            subscriber.undeclare()
        closer = threading.Thread(target=session.close, daemon=True)
        closer.start()
        closer.join(2.0)
        # the orchestrator stops its controller; if one outlived it, it is stopped here by its PID
        for pid in (started.read_text().split() if started.exists() else []):
            try:
                if b"controller-svc" in pathlib.Path(f"/proc/{pid}/cmdline").read_bytes():
                    os.kill(int(pid), 9)
            except (FileNotFoundError, ProcessLookupError):
                pass
        dash.stop()


def long_scenario(tmp_path, stop_s):
    """The paper's scenario with a later stop, so that a run lasts long enough to be interrupted."""
    text = SCENARIO.read_text()
    text = re.sub(r"(?m)^stop = 5\.0$", f"stop = {stop_s}", text)
    text = text.replace('path = "../target/fmu/', f'path = "{ROOT}/target/fmu/')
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
        # Kill the Zenoh side mid-run: the controller, and with it the run (the orchestrator, which the controller's
        # gossip connected to the dashboard, stops when its controller dies), leaving the dashboard no peer.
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


def test_a_dashboard_watching_a_controller_gets_the_orchestrators_announcements(browser, tmp_path):
    # The README's "watch the runs of a controller that listens there": three processes on one endpoint. The
    # dashboard and the orchestrator are both Zenoh peers of the controller, which does not relay between them; the
    # dashboard listens on a free loopback port too, and the controller's gossip brings the orchestrator to it.
    ctrl_port, run = free_port(), "browser-topology"
    controller = Proc([binary("controller-svc"), "--listen", endpoint(ctrl_port)], "controller-svc")
    dash, url = dashboard("--connect", endpoint(ctrl_port))
    try:
        browser.navigate(f"{url}#run={run}")
        browser.wait_for("document.getElementById('pill-zenoh').textContent.includes('link')", 20, "zenoh connected")
        out = tmp_path / "out"
        done = subprocess.run([binary("orchestrator"), "run", str(SCENARIO), "--controller", "external", "--connect",
                               endpoint(ctrl_port), "--run", run, "--no-plots", "--out", str(out)], cwd=ROOT,
                              stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=180)
        assert done.returncode == 0, done.stderr
        summary = json.loads((out / "summary.json").read_text())
        (case,) = summary["cases"]
        # announced: the case under its name, finished, with its metrics (none of which a step message carries)
        browser.wait_for(
            "(() => { const td = document.querySelector('#readout td[data-field=\"seq\"]'); "
            "const p = document.querySelector('#readout td[data-field=\"phase\"]'); "
            f"return td && td.textContent === '499' && td.dataset.case === '{case}' && p.textContent === 'finished' "
            f"&& document.querySelectorAll('#metrics td[data-case=\"{case}\"]').length > 0; }})()",
            30, f"the case shown as {case}, finished, with its metrics")
        shown = browser.evaluate(f"Object.fromEntries([...document.querySelectorAll('#metrics td[data-case=\"{case}\"]')]"
                                 ".map(td => [td.dataset.metric, td.textContent]))")
        assert shown, "no metrics shown"
        for metric, text in shown.items():
            assert digits_agree(text, summary["cases"][case][metric]), f"{metric}: {text} vs summary.json"
        header, rows = read_csv(out / "trajectory.csv")
        final = cells(browser, "final", "final")[case]
        for field, text in final.items():
            assert digits_agree(text, rows[-1][header.index(field)]), f"final {field}: page {text}"
        # the announced geometry is the plant's: the drawing's tip is its end effector
        assert float(browser.evaluate("document.getElementById('arm-caption').dataset.tipError")) < 1e-9
        assert browser.evaluate("document.getElementById('bad').dataset.total") == "0"
    finally:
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
