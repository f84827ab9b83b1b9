#!/usr/bin/env python3
"""The live dashboard's sample latency (Zenoh publish to DOM update) and frame rate, in headless Chromium.

A Zenoh peer of this script publishes telemetry (with stiffness samples) at RATE samples per second for each of
RUNS runs, as a controller would, each sample stamped with a Zenoh timestamp taken just before the put; the
dashboard keeps that timestamp, and the page records, for every telemetry sample it applies, the time its
readout was written into the DOM (performance.timeOrigin + performance.now(), same machine clock). The page also
records the interval between animation frames and the time spent drawing. Nothing here asserts a time: it
measures and prints.

    .venv/bin/python tests/python/dashboard_measure.py [--runs 1] [--rate 100] [--duration 10] [--json FILE]

Needs target/release/vsj-dashboard (cargo build --release -p vsj-dashboard) and Debian's chromium.
"""

import argparse
import json
import math
import os
import pathlib
import subprocess
import sys
import threading
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "examples"))
import cdp  # noqa: E402
import vsj_wire as wire  # noqa: E402

READY = "vsj-dashboard: serving "


def release_dir():
    target = os.environ.get("CARGO_TARGET_DIR")
    base = pathlib.Path(target) if target else ROOT / "target"
    return (base if base.is_absolute() else ROOT / base) / "release"


def free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_dashboard(args, http="127.0.0.1:0"):
    """Starts vsj-dashboard; returns the process and its URL (from the ready line)."""
    proc = subprocess.Popen([str(release_dir() / "vsj-dashboard"), "--http", http, *args], cwd=ROOT,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    line = proc.stdout.readline()
    if not line.startswith(READY):
        proc.kill()
        proc.wait()
        raise RuntimeError(f"vsj-dashboard did not start: {line!r}")
    # keep its stdout drained
    threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()
    return proc, line[len(READY):].strip()


def stop(proc):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def state(t, n=2):
    """A plant state that moves: the arm swings, the base turns, the stiffness switches."""
    q = [0.4 * math.sin(1.3 * t + i) for i in range(n)]
    qd = [0.52 * math.cos(1.3 * t + i) for i in range(n)]
    k = [3000.0 if math.sin(2 * t + i) > 0 else 500.0 for i in range(n)]
    zeros = [0.0] * n
    theta0 = 0.05 * math.sin(t)
    # the tip, from the reference geometry (base.l0 = 0.5, links of 1 m)
    x, y, phi = 0.5 * math.cos(theta0), 0.5 * math.sin(theta0), theta0
    for qi in q:
        phi += qi
        x, y = x + math.cos(phi), y + math.sin(phi)
    return {"base_x": 0.0, "base_y": 0.0, "base_theta": theta0, "base_vx": 0.0, "base_vy": 0.0,
            "base_omega": 0.05 * math.cos(t), "q": q, "qd": qd, "theta_d": zeros, "theta_d_dot": zeros,
            "theta_r": zeros, "theta_r_dot": zeros, "k": k, "deflection": zeros, "tau_spring": zeros, "tau_R": zeros,
            "ee_x": x, "ee_y": y, "ee_vx": 0.0, "ee_vy": 0.0, "momentum_px": 0.0, "momentum_py": 0.0,
            "momentum_l": 0.0, "energy": 1.0}


def announcement(run, steps, step, phase="start"):
    return {"version": 1, "run": run, "case": "soft-grasp", "phase": phase, "joints": 2, "start": 0.0,
            "stop": steps * step, "step": step, "steps": steps,
            "geometry": {"base_l0": 0.5, "link_a": [0.5, 0.5], "link_b": [0.5, 0.5], "k_min": 500.0, "k_max": 3000.0},
            "impact": {"t0": 1.0, "duration": 0.1, "fx": 30.0, "fy": 40.0},
            "final_state": None, "final_t": None, "error": None}


def publish(endpoint, runs, rate, duration):
    """Publishes like a controller at `rate` samples/s per run for `duration` s, each put stamped; returns the
    number of telemetry samples published."""
    import zenoh
    session = zenoh.open(wire.loopback_config(zenoh, [], [endpoint]))
    try:
        deadline = time.monotonic() + 10
        while not list(session.info.peers_zid()):
            if time.monotonic() > deadline:
                raise RuntimeError(f"no peer at {endpoint}")
            time.sleep(0.01)
        time.sleep(0.3)  # the dashboard's subscriptions reach this session
        step = 1.0 / rate
        steps = int(round(duration * rate))
        names = [f"measure-{i}" for i in range(runs)]
        pubs = {}
        for run in names:
            for topic in ("telemetry", "stiffness", "orchestrator/case"):
                pubs[run, topic] = session.declare_publisher(f"vsj/{run}/{topic}", encoding=zenoh.Encoding("application/json"))
            pubs[run, "orchestrator/case"].put(json.dumps(announcement(run, steps, step)))
        began = time.monotonic()
        sent = 0
        for seq in range(steps):
            target = began + seq * step
            pause = target - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            t = seq * step
            s = state(t)
            for run in names:
                command = {"version": 1, "seq": seq, "tau_d": [0.0, 0.0], "brake": [True, True], "tau_r": [0.0, 0.0],
                           "k_cmd": s["k"], "k_desired": s["k"], "theta_r_desired": [0.0, 0.0], "stats": None}
                stiffness = {"version": 1, "run": run, "seq": seq, "t": t, "k_actual": s["k"], "k_desired": s["k"]}
                telemetry = {"version": 1, "run": run, "seq": seq, "t": t, "state": s, "command": command, "refusals": 0}
                pubs[run, "stiffness"].put(json.dumps(stiffness), timestamp=session.new_timestamp())
                pubs[run, "telemetry"].put(json.dumps(telemetry), timestamp=session.new_timestamp())
                sent += 1
        return sent
    finally:
        closer = threading.Thread(target=session.close, daemon=True)
        closer.start()
        closer.join(2.0)


def percentile(values, p):
    if not values:
        return None
    v = sorted(values)
    return v[min(len(v) - 1, int(round(p / 100 * (len(v) - 1))))]


def read_stats(browser):
    return browser.evaluate("JSON.stringify({f: __vsj.frameMs, d: __vsj.drawMs, p: __vsj.publishToDomUs, "
                            "r: __vsj.receiveToDomUs, n: __vsj.samplesApplied})")


def summarise(raw, published):
    s = json.loads(raw)
    frames = s["f"]
    fps = 1000 * len(frames) / sum(frames) if frames else None
    return {
        "telemetry_published": published,
        "telemetry_applied": s["n"],
        "publish_to_dom_ms": {"p50": _ms(percentile(s["p"], 50)), "p99": _ms(percentile(s["p"], 99)), "samples": len(s["p"])},
        "receive_to_dom_ms": {"p50": _ms(percentile(s["r"], 50)), "p99": _ms(percentile(s["r"], 99))},
        "frames_per_s": fps,
        "frame_interval_ms": {"p50": percentile(frames, 50), "p99": percentile(frames, 99), "max": max(frames) if frames else None},
        "draw_ms": {"p50": percentile(s["d"], 50), "p99": percentile(s["d"], 99)},
    }


def _ms(us):
    return None if us is None else us / 1000.0


def measure(browser, url, endpoint, runs=1, rate=100, duration=10.0):
    """Publishes the synthetic stream while the page watches run measure-0; returns the summary."""
    browser.navigate(url + "#run=measure-0")
    browser.wait_for("document.getElementById('pill-server').textContent === 'server: connected'", 20, "page connected")
    browser.evaluate("(() => { for (const k of ['frameMs','drawMs','publishToDomUs','receiveToDomUs']) __vsj[k] = []; "
                     "__vsj.samplesApplied = 0; __vsj.record = true; return true; })()")
    published = publish(endpoint, runs, rate, duration)
    time.sleep(0.5)
    browser.evaluate("(() => { __vsj.record = false; return true; })()")
    out = summarise(read_stats(browser), published // runs)
    out.update({"runs": runs, "rate_per_run": rate, "duration_s": duration})
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=1, help="runs published at once (the page watches one)")
    p.add_argument("--rate", type=float, default=100.0, help="samples per second per run")
    p.add_argument("--duration", type=float, default=10.0, help="seconds of publishing")
    p.add_argument("--json", type=pathlib.Path, help="also write the figures to this file")
    args = p.parse_args(argv)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    dash, url = start_dashboard(["--listen", endpoint])
    try:
        with cdp.Browser() as browser:
            result = measure(browser, url, endpoint, args.runs, args.rate, args.duration)
    finally:
        stop(dash)
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
