"""The Python user stories (issue 4, item 5): the examples under examples/ against the real binaries.

- monitor_stiffness.py sees every step's StiffnessSample of a run, in order;
- python_controller.py, behind `orchestrator run --controller external` (either side listening), gives the Rust
  fixed-policy trajectory (bincode and JSON, with and without the contact latch), refuses bad requests with the same
  error codes as controller-svc, and exits cleanly on SIGINT/SIGTERM;
- simulate_with_fmpy.py gives the `--controller none` trajectory;
- a garbage payload to controller-svc gets a `decode` error reply, and the next valid run works.

Every test starts its own processes and stops them by PID (terminate, then kill, always waited for), uses
loopback TCP only (peer mode, multicast scouting off) on ports picked free by the OS, and bounds every wait.
The binaries come from target/release (or $CARGO_TARGET_DIR/release): build them with
`cargo build --release -p orchestrator -p controller-svc` and the FMU with `cargo xtask fmu`.
"""

import contextlib
import csv
import json
import math
import os
import pathlib
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
SCENARIO = ROOT / "scenarios" / "paper.toml"
STEPS = 500
sys.path.insert(0, str(EXAMPLES))
import vsj_wire as wire  # noqa: E402

import zenoh  # noqa: E402  (eclipse-zenoh, tests/python/requirements.txt: a missing one is an error, not a skip)


def release_dir():
    target = os.environ.get("CARGO_TARGET_DIR")
    base = pathlib.Path(target) if target else ROOT / "target"
    if not base.is_absolute():
        base = ROOT / base
    return base / "release"


def binary(name):
    path = release_dir() / name
    if not path.is_file():
        pytest.fail(f"{path} is missing: build it with `cargo build --release -p orchestrator -p controller-svc`",
                    pytrace=False)
    return str(path)


@pytest.fixture(scope="module", autouse=True)
def _prerequisites():
    binary("orchestrator")
    binary("controller-svc")
    fmu = ROOT / "target" / "fmu" / "vsj_space_manipulator.fmu"
    if not fmu.is_file():
        pytest.fail(f"{fmu} is missing: run `cargo xtask fmu` first", pytrace=False)


def free_port():
    """A TCP port on 127.0.0.1 that the OS reports free (bound to port 0, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def endpoint(port):
    return f"tcp/127.0.0.1:{port}"


class Proc:
    """A child process whose stdout and stderr lines are collected by reader threads."""

    def __init__(self, args, name):
        self.name, self.args = name, [str(a) for a in args]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.p = subprocess.Popen(self.args, cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, bufsize=1, env=env)
        self.lines = {"stdout": [], "stderr": []}
        self.cond = threading.Condition()
        self.readers = [threading.Thread(target=self._read, args=(stream, getattr(self.p, stream)), daemon=True)
                        for stream in self.lines]
        for r in self.readers:
            r.start()

    def _read(self, stream, pipe):
        for line in pipe:
            with self.cond:
                self.lines[stream].append(line.rstrip("\n"))
                self.cond.notify_all()
        with self.cond:
            self.cond.notify_all()

    def log(self):
        with self.cond:
            return (f"--- {self.name}: {' '.join(self.args)} (rc {self.p.poll()})\n"
                    + "\n".join(self.lines["stdout"][-20:]) + "\n--- stderr\n" + "\n".join(self.lines["stderr"][-40:]))

    def wait_for(self, stream, needle, timeout=10.0):
        """Waits until a line of `stream` contains `needle`; fails on timeout or if the process exits first."""
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                if any(needle in line for line in self.lines[stream]):
                    return
                left = deadline - time.monotonic()
                if left <= 0:
                    pytest.fail(f"{self.name}: no {needle!r} on {stream} within {timeout} s\n{self.log()}")
                if self.p.poll() is not None and not any(r.is_alive() for r in self.readers):
                    pytest.fail(f"{self.name} exited before printing {needle!r}\n{self.log()}")
                self.cond.wait(min(left, 0.1))

    def wait(self, timeout):
        try:
            rc = self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{self.name} did not exit within {timeout} s\n{self.log()}")
        for r in self.readers:
            r.join(2.0)
        return rc

    def stop(self):
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(5)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(5)
        for r in self.readers:
            r.join(2.0)


@contextlib.contextmanager
def started(args, name):
    proc = Proc(args, name)
    try:
        yield proc
    finally:
        proc.stop()


def controller_svc(port, *extra):
    """controller-svc listening on `port`, fixed policy, ready once it serves."""
    return started([binary("controller-svc"), "--listen", endpoint(port), "--policy", "fixed", *extra],
                   "controller-svc")


def python_example(script, *args):
    return [sys.executable, str(EXAMPLES / script), *args]


def orchestrate(out, *args, scenario=SCENARIO, timeout=60):
    """`orchestrator run`; returns the trajectory (header, rows). Fails with the output on a non-zero exit."""
    cmd = [binary("orchestrator"), "run", str(scenario), "--no-plots", "--out", str(out), *args]
    try:
        done = subprocess.run(cmd, cwd=ROOT, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"orchestrator did not finish within {timeout} s: {' '.join(cmd)}\n{e.stderr}")
    assert done.returncode == 0, f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stdout}\n{done.stderr}"
    return read_csv(pathlib.Path(out) / "trajectory.csv")


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    return header, [[float(x) if x != "" else math.nan for x in row] for row in rows[1:]]


def max_abs_difference(a, b, columns):
    """Max |a - b| over `columns` (by name) of two trajectories; NaN cells must coincide."""
    (ha, ra), (hb, rb) = a, b
    assert len(ra) == len(rb)
    worst, where = 0.0, None
    for name in columns:
        ia, ib = ha.index(name), hb.index(name)
        for k, (x, y) in enumerate(zip(ra, rb)):
            xa, yb = x[ia], y[ib]
            if math.isnan(xa) or math.isnan(yb):
                assert math.isnan(xa) and math.isnan(yb), f"{name} row {k}: {xa} vs {yb}"
                continue
            d = abs(xa - yb)
            if d > worst:
                worst, where = d, (name, k)
    return worst, where


@pytest.fixture(scope="module")
def rust_fixed(tmp_path_factory):
    """The Rust fixed-policy run: controller-svc spawned by the orchestrator, bincode."""
    return orchestrate(tmp_path_factory.mktemp("rust-fixed"), "--policy", "fixed")


def assert_full_run(trajectory):
    header, rows = trajectory
    assert len(rows) == STEPS + 1, f"{len(rows)} rows"
    assert [r[0] for r in rows] == [k * 0.01 for k in range(STEPS + 1)]
    cmd = [i for i, h in enumerate(header) if h.startswith("cmd.")]
    assert cmd and all(not math.isnan(rows[k][i]) for k in range(STEPS) for i in cmd)
    assert all(math.isnan(rows[-1][i]) for i in cmd), "the last row has no command"


def scenario_variant(tmp_path, name, controller_lines="", extra=""):
    """scenarios/paper.toml with lines added to its [controller] table and/or appended tables."""
    text = SCENARIO.read_text()
    assert "\n[controller]\n" in text
    text = text.replace("\n[controller]\n", "\n[controller]\n" + controller_lines, 1) + extra
    # A relative fmu.path is relative to the scenario file: this copy lives elsewhere.
    text = text.replace('path = "../target/fmu/', f'path = "{ROOT}/target/fmu/', 1)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


# -------------------------------------------------------------------------------------------- monitor

@pytest.mark.parametrize("encoding", ["bincode", "json"])
def test_monitor_receives_every_sample_in_order(tmp_path, encoding):
    scenario = SCENARIO if encoding == "bincode" else scenario_variant(tmp_path, "json", 'encoding = "json"\n')
    port = free_port()
    with controller_svc(port) as svc:
        svc.wait_for("stderr", "serving")
        monitor_args = python_example("monitor_stiffness.py", "--connect", endpoint(port), "--count", STEPS,
                                      "--timeout", 40, "--format", "jsonl")
        with started(monitor_args, "monitor_stiffness.py") as mon:
            mon.wait_for("stdout", "# subscribed to vsj/default/stiffness")
            trajectory = orchestrate(tmp_path / "run", "--controller", "external", "--connect", endpoint(port),
                                     "--policy", "fixed", scenario=scenario)
            assert mon.wait(20) == 0, mon.log()
            lines = [line for line in mon.lines["stdout"] if not line.startswith("#")]
    samples = [json.loads(line) for line in lines]
    print(f"monitor received {len(samples)} samples ({encoding})")
    assert len(samples) == STEPS
    assert [s["seq"] for s in samples] == list(range(STEPS))
    assert [s["t"] for s in samples] == [k * 0.01 for k in range(STEPS)]
    assert all(s["run"] == "default" and s["version"] == 1 for s in samples)
    # each sample carries the measured k of its step and the command's k_desired
    header, rows = trajectory
    assert_full_run(trajectory)
    for i in (1, 2):
        k, kd = header.index(f"k[{i}]"), header.index(f"cmd.k_desired[{i}]")
        assert [s["k_actual"][i - 1] for s in samples] == [r[k] for r in rows[:STEPS]]
        assert [s["k_desired"][i - 1] for s in samples] == [r[kd] for r in rows[:STEPS]]


def test_monitor_times_out_without_samples():
    port = free_port()
    with controller_svc(port) as svc:
        svc.wait_for("stderr", "serving")
        args = python_example("monitor_stiffness.py", "--connect", endpoint(port), "--count", 3, "--timeout", 1)
        with started(args, "monitor_stiffness.py") as mon:
            assert mon.wait(15) == 1, mon.log()
            assert any("timeout after 0 of 3 samples" in line for line in mon.lines["stderr"]), mon.log()


# -------------------------------------------------------------------------------------------- python controller

def test_python_controller_reproduces_the_rust_fixed_policy(tmp_path, rust_fixed):
    json_scenario = scenario_variant(tmp_path, "paper-json", controller_lines='encoding = "json"\n')
    # With the contact output unconnected the controller never sees the impact: it never brakes and holds the
    # joints with the PD all along, through the impact's motion, so the PD law itself is compared too.
    pd_scenario = scenario_variant(tmp_path, "paper-pd", extra='\n[connections]\ncontact = ""\n')
    rust_pd = orchestrate(tmp_path / "rust-pd", "--policy", "fixed", scenario=pd_scenario)
    port = free_port()
    args = python_example("python_controller.py", "--listen", endpoint(port), "--steps", 3 * STEPS)
    with started(args, "python_controller.py") as ctl:
        ctl.wait_for("stdout", "ready")
        external = ["--controller", "external", "--connect", endpoint(port), "--policy", "fixed"]
        python_bincode = orchestrate(tmp_path / "bincode", *external)
        python_json = orchestrate(tmp_path / "json", *external, scenario=json_scenario)
        python_pd = orchestrate(tmp_path / "pd", *external, scenario=pd_scenario)
        assert ctl.wait(15) == 0, ctl.log()  # --steps: it leaves by itself after the 1500 served requests
        assert any(f"{3 * STEPS} requests served, 0 refused" in line for line in ctl.lines["stderr"]), ctl.log()
    header = rust_fixed[0]
    for run in (python_bincode, python_json, python_pd, rust_pd):
        assert run[0] == header
        assert_full_run(run)
    columns = header[1:]  # every output and every command column
    for label, ours, theirs in (("bincode", python_bincode, rust_fixed), ("json", python_json, rust_fixed),
                                ("pd, no contact", python_pd, rust_pd)):
        worst, where = max_abs_difference(ours, theirs, columns)
        print(f"python ({label}) vs rust fixed: max |diff| = {worst:.3g}" + (f" at {where}" if where else ""))
        assert worst <= 1e-12, (label, where)
    # the paper run exercised the brake latch from the first contact; before it the arm is at rest (tau_d = 0)
    contact, brake = header.index("contact"), header.index("cmd.brake[1]")
    first = next(k for k, r in enumerate(rust_fixed[1]) if r[contact] == 1.0)
    assert first == 200
    assert all(r[brake] == 0.0 for r in rust_fixed[1][:first])
    assert all(r[brake] == 1.0 for r in rust_fixed[1][first:STEPS])
    # the no-contact run exercised the PD with the arm moving
    tau_d = [header.index(f"cmd.tau_d[{i}]") for i in (1, 2)]
    assert all(r[brake] == 0.0 for r in rust_pd[1][:STEPS])
    assert sum(1 for r in rust_pd[1][:STEPS] if r[tau_d[0]] != 0.0 and r[tau_d[1]] != 0.0) > 250
    assert max(abs(r[i]) for r in rust_pd[1][:STEPS] for i in tau_d) > 1e-3


def test_python_controller_connects_to_a_listening_orchestrator(tmp_path, rust_fixed):
    """The other topology: the orchestrator listens (as with no endpoint, but on a free port), the controller dials."""
    port = free_port()
    out = tmp_path / "run"
    orchestrator = [binary("orchestrator"), "run", SCENARIO, "--no-plots", "--out", out, "--controller", "external",
                    "--listen", endpoint(port), "--policy", "fixed"]
    with started(orchestrator, "orchestrator") as orch:
        time.sleep(0.2)  # not needed for correctness (Zenoh retries the connection), it just orders the start
        args = python_example("python_controller.py", "--connect", endpoint(port), "--steps", STEPS)
        with started(args, "python_controller.py") as ctl:
            assert orch.wait(30) == 0, orch.log()
            assert ctl.wait(15) == 0, ctl.log()
    run = read_csv(out / "trajectory.csv")
    assert run[0] == rust_fixed[0]
    assert_full_run(run)
    assert max_abs_difference(run, rust_fixed, run[0][1:])[0] == 0.0


def state(n=2, value=0.0):
    s = {name: value for name in wire.STATE_SCALARS_HEAD + wire.STATE_SCALARS_TAIL}
    s.update({name: [value] * n for name in wire.STATE_VECTORS})
    return s


def request(run="x", seq=0, n=2, **changes):
    m = dict(version=1, run=run, seq=seq, t=0.01 * seq, dt=0.01, contact=False, state=state(n))
    m.update(changes)
    return m


def bad_requests(run):
    """(name, payload, is JSON, expected code, expected seq) of requests a controller must refuse, in sending order."""
    nan_state = state()
    nan_state["qd"] = [0.0, float("nan")]
    ragged = state()
    ragged["theta_r"] = [0.0, 0.0, 0.0]
    b = wire.encode_step_request
    return [
        ("not started", b(request(run, seq=5)), False, "sequence", 5),
        ("garbage", b"\xde\xad\xbe\xef garbage", False, "decode", 0),
        ("truncated", b(request(run))[:-3], False, "decode", 0),
        ("trailing", b(request(run)) + b"\x00", False, "decode", 0),
        ("bad bool", _bad_bool(b(request(run)), run), False, "decode", 0),
        ("json garbage", b"{not json", True, "decode", 0),
        ("json null", b'{"version": 1, "run": "%s", "seq": 0, "t": null}' % run.encode(), True, "decode", 0),
        ("version", b(request(run, version=2, seq=3)), False, "version", 3),
        ("run", b(request("other", seq=4)), False, "run", 4),
        ("non-finite", b(request(run, state=nan_state)), False, "non_finite", 0),
        ("ragged", b(request(run, seq=6, state=ragged)), False, "length", 6),
        ("three joints", b(request(run, seq=0, n=3)), False, "length", 0),
        ("dt", b(request(run, seq=7, dt=0.0)), False, "decode", 7),
        ("json version", wire.encode_step_request(request(run, version=9, seq=2), True), True, "version", 2),
    ]


def _bad_bool(payload, run):
    """The request with its `contact` byte set to 2 (only 0 and 1 are bools)."""
    at = 4 + 8 + len(run.encode()) + 8 + 8 + 8
    assert payload[at] == 0
    return payload[:at] + b"\x02" + payload[at + 1:]


def ask(session, key, payload, json_encoded, timeout=5.0):
    """One query; returns the list of (ok, decoded message) replies."""
    replies = []
    for reply in session.get(key, payload=payload, encoding=wire.mime(json_encoded), timeout=timeout):
        if reply.ok is not None:
            enc = wire.is_json(reply.ok.encoding)
            assert enc == json_encoded, f"reply encoding {reply.ok.encoding}"
            replies.append((True, wire.decode_step_reply(reply.ok.payload.to_bytes(), enc)))
        else:
            enc = wire.is_json(reply.err.encoding)
            assert enc == json_encoded, f"error reply encoding {reply.err.encoding}"
            replies.append((False, wire.decode_error_reply(reply.err.payload.to_bytes(), enc)))
    return replies


@contextlib.contextmanager
def client(port, key):
    """A Python zenoh session connected to `port`, once a queryable on `key` matches."""
    session = zenoh.open(wire.loopback_config(zenoh, connect=[endpoint(port)]))
    try:
        querier = session.declare_querier(key, timeout=5.0)
        deadline = time.monotonic() + 10
        while not querier.matching_status.matching:
            assert time.monotonic() < deadline, f"no queryable on {key} reached on port {port}"
            time.sleep(0.01)
        querier.undeclare()
        yield session
    finally:
        closer = threading.Thread(target=session.close, daemon=True)
        closer.start()
        closer.join(5)


def refusals(port, run):
    key = f"vsj/{run}/controller/step"
    got = []
    with client(port, key) as session:
        for name, payload, json_encoded, code, seq in bad_requests(run):
            replies = ask(session, key, payload, json_encoded)
            assert len(replies) == 1, (name, replies)
            ok, message = replies[0]
            assert not ok, (name, message)
            got.append((name, message["code"], message["seq"]))
            assert message["version"] == 1 and message["message"], (name, message)
            assert (message["code"], message["seq"]) == (code, seq), (name, message)
        # still serving: a valid first step and an out-of-order one
        replies = ask(session, key, wire.encode_step_request(request(run, seq=0)), False)
        assert [ok for ok, _ in replies] == [True] and replies[0][1]["seq"] == 0, replies
        replies = ask(session, key, wire.encode_step_request(request(run, seq=2)), False)
        assert [(ok, m.get("code")) for ok, m in replies] == [(False, "sequence")], replies
    return got


def test_garbage_to_controller_svc_gets_a_decode_error_and_the_next_run_works(tmp_path, rust_fixed):
    port = free_port()
    with controller_svc(port) as svc:
        svc.wait_for("stderr", "serving")
        key = "vsj/x/controller/step"
        with client(port, key) as session:
            replies = ask(session, key, b"\x00\x01 this is not a StepRequest \xff", False)
            assert len(replies) == 1 and not replies[0][0], replies
            error = replies[0][1]
            print(f"controller-svc answered the garbage with {error}")
            assert error["code"] == "decode" and error["seq"] == 0 and error["version"] == 1
        run = orchestrate(tmp_path / "after", "--controller", "external", "--connect", endpoint(port),
                          "--run", "x", "--policy", "fixed")
        assert svc.p.poll() is None, svc.log()
    assert_full_run(run)
    assert run[0] == rust_fixed[0]
    assert max_abs_difference(run, rust_fixed, run[0][1:])[0] == 0.0


def test_python_controller_refuses_bad_requests_like_controller_svc():
    run = "x"
    svc_port, py_port = free_port(), free_port()
    with controller_svc(svc_port) as svc:
        svc.wait_for("stderr", "serving")
        rust = refusals(svc_port, run)
    args = python_example("python_controller.py", "--listen", endpoint(py_port), "--run", run)
    with started(args, "python_controller.py") as ctl:
        ctl.wait_for("stdout", "ready")
        python = refusals(py_port, run)
        # SIGINT: a clean exit
        ctl.p.send_signal(signal.SIGINT)
        assert ctl.wait(10) == 0, ctl.log()
        assert any("1 requests served" in line for line in ctl.lines["stderr"]), ctl.log()
    assert python == rust


def test_python_controller_exits_cleanly_on_sigterm():
    port = free_port()
    with started(python_example("python_controller.py", "--listen", endpoint(port)), "python_controller.py") as ctl:
        ctl.wait_for("stdout", "ready")
        t0 = time.monotonic()
        ctl.p.send_signal(signal.SIGTERM)
        assert ctl.wait(10) == 0, ctl.log()
        assert time.monotonic() - t0 < 5
        assert any("stopping (0 requests served, 0 refused)" in line for line in ctl.lines["stderr"]), ctl.log()
        assert not any("Traceback" in line for line in ctl.lines["stderr"]), ctl.log()


# -------------------------------------------------------------------------------------------- fmpy

def test_fmpy_matches_the_orchestrator_without_controller(tmp_path):
    out = tmp_path / "fmpy.csv"
    done = subprocess.run(python_example("simulate_with_fmpy.py", "--out", out), cwd=ROOT, capture_output=True,
                          text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stdout + done.stderr
    fmpy_run = read_csv(out)
    none_run = orchestrate(tmp_path / "none", "--controller", "none")
    assert fmpy_run[0] == none_run[0], "same columns: time and every output, no cmd.*"
    assert not any(h.startswith("cmd.") for h in none_run[0])
    assert len(fmpy_run[1]) == len(none_run[1]) == STEPS + 1
    worst, where = max_abs_difference(fmpy_run, none_run, none_run[0])
    print(f"fmpy vs orchestrator --controller none: max |diff| = {worst:.3g}" + (f" at {where}" if where else ""))
    # the same FMU binary, the same calls in the same order and CSV numbers in round-trip form: bit for bit
    assert worst == 0.0, where
    assert fmpy_run[1] == none_run[1]
    # and the run is the paper's: the impact acts over [2, 2.1)
    contact = none_run[0].index("contact")
    assert [k for k, r in enumerate(none_run[1]) if r[contact] == 1.0] == list(range(200, 210))
