"""The test FMUs of tests/fmus (models other than our plant, FMI 2.0 and 3.0; `cargo xtask test-fmus`)
under fmpy, and the orchestrator against fmpy on them.

- fmpy's validator finds no problem in any of them, and fmutool's checker calls each compliant;
- `orchestrator run <scenario> --controller none` and fmpy.simulate_fmu with the same step and start values give
  the same columns and the same trajectory bit for bit. Both call the same binary in the same order (instantiate,
  set the start values, initialize, then read every output and doStep at each point); fmpy's step size is
  (start + (n+1) h) - (start + n h), a few ulps off h, which these FMUs absorb because they cut every step into
  fixed internal steps;
- an independent computation agrees with both: scipy's solve_ivp for the oscillator, the closed-form bounce times
  and flight parabolas for the ball, exp(lambda t) for Dahlquist's equation;
- the Stair FMUs (2.0 and 3.0) ask to end the simulation at t = 9, before the stop time: fmpy and the orchestrator
  both stop there with the same 46 rows, and the orchestrator calls it a success;
- through fmpy's low-level API, illegal calls, NaN, bad parameters, mistyped reads and foreign or freed FMU states are
  refused, and the instance recovers after a reset.

The scenarios are tests/fmus/scenarios/*.toml; the orchestrator binary comes from target/release (or
$CARGO_TARGET_DIR/release): `cargo build --release -p orchestrator`.
"""

import csv
import math
import os
import pathlib
import shutil
import subprocess
import sys
import tomllib

import numpy as np
import pytest
import fmpy
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "tests" / "fmus" / "scenarios"
MODELS = ["damped_oscillator", "bouncing_ball", "dahlquist", "stair", "stair3"]
# the FMUs that ask to end the simulation at their end_time, before the stop time (FMI 2.0's Discard with
# fmi2Terminated, FMI 3.0's terminateSimulation): fmpy stops there, and so must the orchestrator
ENDS_ITSELF = {"stair", "stair3"}


def fmu_path(name):
    path = ROOT / "target" / "fmu" / "tests" / f"{name}.fmu"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run `cargo xtask test-fmus`", pytrace=False)
    return str(path)


def orchestrator():
    target = os.environ.get("CARGO_TARGET_DIR")
    base = pathlib.Path(target) if target else ROOT / "target"
    if not base.is_absolute():
        base = ROOT / base
    path = base / "release" / "orchestrator"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run `cargo build --release -p orchestrator`", pytrace=False)
    return str(path)


def scenario(name):
    with open(SCENARIOS / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def run_alone(name, tmp_path):
    """`orchestrator run --controller none`: the header and rows of its trajectory.csv."""
    out = tmp_path / name
    done = subprocess.run([orchestrator(), "run", str(SCENARIOS / f"{name}.toml"), "--controller", "none",
                           "--no-plots", "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stdout + done.stderr
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def simulate(name):
    """fmpy.simulate_fmu with the scenario's experiment and start values, every output recorded."""
    s = scenario(name)
    e = s["experiment"]
    outputs = [v.name for v in read_model_description(fmu_path(name)).modelVariables if v.causality == "output"]
    result = fmpy.simulate_fmu(fmu_path(name), fmi_type="CoSimulation", start_time=e["start"],
                               stop_time=e["stop"], output_interval=e["step"],
                               start_values=s.get("parameters", {}), output=outputs)
    return ["time"] + outputs, np.column_stack([result[n].astype(np.float64) for n in ["time"] + outputs])


@pytest.mark.parametrize("name", MODELS)
def test_fmpy_validate_finds_no_problems(name):
    assert validate_fmu(fmu_path(name)) == []
    cli = subprocess.run([str(pathlib.Path(sys.executable).with_name("fmpy")), "validate", fmu_path(name)],
                         capture_output=True, text=True)
    assert cli.returncode == 0, cli.stdout + cli.stderr


@pytest.mark.parametrize("name", MODELS)
def test_fmutool_finds_them_compliant(name):
    fmutool = shutil.which("fmutool") or str(pathlib.Path(sys.executable).with_name("fmutool"))
    out = subprocess.run([fmutool, "-input", fmu_path(name), "-check"], capture_output=True, text=True)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert "No semantic error" in text and "ERROR" not in text, text


@pytest.mark.parametrize("name", MODELS)
def test_the_orchestrator_and_fmpy_give_the_same_trajectory_bit_for_bit(name, tmp_path):
    header, rows = run_alone(name, tmp_path)
    fmpy_header, fmpy_rows = simulate(name)
    assert header == fmpy_header, "time and every output, in model order"
    s = scenario(name)
    e = s["experiment"]
    if name in ENDS_ITSELF:
        end = s["parameters"]["end_time"]
        assert end < e["stop"] and rows[-1, 0] == end
        assert len(rows) == round((end - e["start"]) / e["step"]) + 1
    else:
        assert len(rows) == round((e["stop"] - e["start"]) / e["step"]) + 1
    assert rows.shape == fmpy_rows.shape
    differ = np.argwhere(rows != fmpy_rows)
    assert len(differ) == 0, [(header[j], rows[i, 0], rows[i, j], fmpy_rows[i, j]) for i, j in differ[:5]]


def column(header, rows, name):
    return rows[:, header.index(name)]


def test_the_oscillator_matches_an_independent_integration(tmp_path):
    header, rows = run_alone("damped_oscillator", tmp_path)
    p = {"mass": 1.0, "damping": 0.4, "stiffness": 4.0, "x0": 1.0, "v0": 0.0, "threshold": 0.5}
    p.update(scenario("damped_oscillator")["parameters"])
    t = column(header, rows, "time")
    sol = solve_ivp(lambda _, y: [y[1], -(p["damping"] * y[1] + p["stiffness"] * y[0]) / p["mass"]],
                    (t[0], t[-1]), [p["x0"], p["v0"]], t_eval=t, method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    assert np.max(np.abs(column(header, rows, "position") - sol.y[0])) < 1e-8
    assert np.max(np.abs(column(header, rows, "velocity") - sol.y[1])) < 1e-8
    # the Boolean and Integer outputs follow the position
    x = column(header, rows, "position")
    assert np.array_equal(column(header, rows, "above"), (x > p["threshold"]).astype(float))
    signs = np.sign(x)
    assert column(header, rows, "crossings")[-1] == np.count_nonzero(signs[1:] != signs[:-1])


def test_the_ball_bounces_at_the_closed_form_times(tmp_path):
    header, rows = run_alone("bouncing_ball", tmp_path)
    p = {"gravity": 9.81, "restitution": 0.7, "h0": 1.0, "min_bounce_speed": 0.1}
    p.update(scenario("bouncing_ball")["parameters"])
    g, e, h0 = p["gravity"], p["restitution"], p["h0"]
    v1 = math.sqrt(2 * g * h0)
    times, speed = [math.sqrt(2 * h0 / g)], e * v1
    while speed >= p["min_bounce_speed"]:
        times.append(times[-1] + 2 * speed / g)
        speed *= e
    t, h = column(header, rows, "time"), column(header, rows, "height")
    bounces = column(header, rows, "bounces")
    for k, tk in enumerate(t):
        n = sum(b <= tk for b in times)
        assert bounces[k] == n, tk
        if n == 0:
            expected = h0 - 0.5 * g * tk * tk
        elif n == len(times):
            expected = 0.0
        else:
            v, tau = e ** n * v1, tk - times[n - 1]
            expected = v * tau - 0.5 * g * tau * tau
        assert abs(h[k] - expected) < 1e-9, tk
    assert np.all(h >= 0.0)
    assert np.array_equal(column(header, rows, "resting"), (bounces == len(times)).astype(float))


def test_dahlquist_decays_as_the_exponential(tmp_path):
    header, rows = run_alone("dahlquist", tmp_path)
    lam = scenario("dahlquist")["parameters"]["lambda"]
    t, x = column(header, rows, "time"), column(header, rows, "x")
    assert np.max(np.abs(x / np.exp(lam * t) - 1.0)) < 1e-11
    assert np.array_equal(column(header, rows, "steps"), np.round(t / 1e-3))


# ----------------------------------------------------------------------------------------- refusals

def slave(name, instance):
    """An instantiated fmpy slave of test FMU `name` (its low-level API), logging into `log`."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    md = read_model_description(fmu_path(name))
    kind = FMU2Slave if md.fmiVersion == "2.0" else FMU3Slave
    fmu = kind(guid=md.guid, unzipDirectory=extract(fmu_path(name)), modelIdentifier=md.coSimulation.modelIdentifier,
               instanceName=instance)
    fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def test_illegal_calls_are_refused_and_a_reset_recovers():
    from fmpy.fmi1 import FMICallException
    fmu, vr = slave("damped_oscillator", "a")
    with pytest.raises(FMICallException):
        fmu.doStep(0.0, 0.01)  # before initialization
    with pytest.raises(FMICallException):
        fmu.setupExperiment(startTime=0.0)  # the instance failed: only a reset helps
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException):
        fmu.setReal([vr["force"]], [float("nan")])  # NaN is refused
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["mass"]], [0.0])
    fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        fmu.exitInitializationMode()  # mass must be > 0
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        fmu.getFMUstate()  # no canGetAndSetFMUstate
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        fmu.getReal([vr["crossings"]])  # an Integer read as Real
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.01)
    assert fmu.getInteger([vr["crossings"]]) == [0]
    fmu.terminate()
    fmu.freeInstance()


def test_an_fmi3_state_is_only_restored_into_its_own_instance():
    from fmpy.fmi1 import FMICallException
    a, vr = slave("dahlquist", "a")
    b, _ = slave("dahlquist", "b")
    for fmu in (a, b):
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
    a.doStep(0.0, 0.5)
    state = a.getFMUState()
    saved = a.getFloat64([vr["x"]])
    a.doStep(0.5, 0.5)
    with pytest.raises(FMICallException):
        b.setFMUState(state)  # not b's
    a.setFMUState(state)
    assert a.getFloat64([vr["x"]]) == saved
    assert a.getUInt64([vr["steps"]]) == [500]
    a.freeFMUState(state)
    with pytest.raises(FMICallException):
        a.setFMUState(state)  # freed
    for fmu in (a, b):
        fmu.freeInstance()
