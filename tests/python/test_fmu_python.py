"""The packaged FMU under independent Python tools: fmpy's validator and simulator,
fmu-manipulation-toolbox's checker, and an independent numpy/scipy model of the same equations."""

import shutil
import subprocess
import sys

import numpy as np
import fmpy
from fmpy.validation import validate_fmu

import reference_model as ref

H = 0.01


def test_fmpy_validate_finds_no_problems(fmu_path):
    assert validate_fmu(fmu_path) == []
    fmpy_cli = str(__import__("pathlib").Path(sys.executable).with_name("fmpy"))
    cli = subprocess.run([fmpy_cli, "validate", fmu_path], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stdout + cli.stderr


def test_fmutool_check_passes(fmu_path):
    fmutool = shutil.which("fmutool") or str(__import__("pathlib").Path(sys.executable).with_name("fmutool"))
    out = subprocess.run([fmutool, "-input", fmu_path, "-check"], capture_output=True, text=True)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert "No semantic error" in text and "ERROR" not in text, text


def test_paper_scenario_under_fmpy(fmu_path):
    result = fmpy.simulate_fmu(fmu_path, fmi_type="CoSimulation", start_time=0.0, stop_time=5.0, output_interval=H,
                               output=["momentum.Px", "momentum.Py", "momentum.L", "contact", "energy", "base.omega", "k[1]"])
    t = result["time"]
    assert len(t) == 501
    # the impulse: dP = F * duration = (3, 4) N s; nothing before the impact
    assert abs(result["momentum.Px"][-1] - 3.0) < 1e-6 and abs(result["momentum.Py"][-1] - 4.0) < 1e-6
    before = t < 2.0 - 1e-9
    assert np.all(result["momentum.L"][before] == 0.0) and np.all(result["base.omega"][before] == 0.0)
    contact = result["contact"].astype(bool)
    assert np.array_equal(np.flatnonzero(contact), np.arange(200, 210)), np.flatnonzero(contact)
    # after the impact, with no damping-free path, the body angular momentum is constant again
    after = t > 2.1 + 1e-9
    assert np.ptp(result["momentum.L"][after]) < 1e-8
    assert np.all(result["energy"] >= -1e-12)
    assert np.all(np.diff(result["energy"][after]) <= 1e-12), "damped and unforced: energy never rises"


def test_direct_mode_follows_k_cmd_and_brake_under_fmpy(fmu_path):
    times = np.arange(0.0, 5.0 + H / 2, H)
    signal = np.zeros(len(times), dtype=[("time", np.float64), ("k_cmd[1]", np.float64), ("k_cmd[2]", np.float64),
                                         ("brake[1]", np.bool_), ("brake[2]", np.bool_)])
    signal["time"] = times
    signal["k_cmd[1]"] = np.where(times < 2.0 - 1e-9, 3000.0, 800.0)
    signal["k_cmd[2]"] = np.where(times < 3.0 - 1e-9, 3000.0, 100.0)  # below k_min: clamped
    signal["brake[1]"] = signal["brake[2]"] = times >= 2.0 - 1e-9
    result = fmpy.simulate_fmu(fmu_path, fmi_type="CoSimulation", start_time=0.0, stop_time=5.0, output_interval=H,
                               start_values={"stiffness_mode": 1}, input=signal,
                               output=["k[1]", "k[2]", "theta_d_dot[1]", "theta_d_dot[2]", "theta_r[1]", "tau_R[1]",
                                       "qd[1]", "base.omega"])
    t = result["time"]
    # k is sampled at the start of each step: the output at t + h shows the command at t
    assert np.all(result["k[1]"][t <= 2.0 + 1e-9] == 3000.0)
    assert np.all(result["k[1]"][t > 2.0 + 1e-9] == 800.0)
    assert np.all(result["k[2]"][t > 3.0 + 1e-9] == 500.0), "k_cmd below k_min is clamped"
    braked = t > 2.0 + 1e-9
    assert np.all(result["theta_d_dot[1]"][braked] == 0.0) and np.all(result["theta_d_dot[2]"][braked] == 0.0)
    assert np.ptp(result["theta_r[1]"]) == 0.0 and np.all(result["tau_R[1]"] == 0.0)
    assert np.max(np.abs(result["qd[1]"][braked])) > 1e-3, "the impact moves the joints"


def compare_with_reference(fmu_result, rows, names):
    worst = {}
    for name in names:
        expected = np.array([r[name] for r in rows])
        got = fmu_result[name]
        scale = max(np.max(np.abs(expected)), 1e-300)
        worst[name] = np.max(np.abs(got - expected)) / scale
    return worst


def test_fmu_matches_an_independent_model_in_motor_mode(fmu_path):
    names = ["base.omega", "base.theta", "q[1]", "q[2]", "qd[1]", "qd[2]", "theta_d_dot[1]", "theta_r[1]",
             "k[1]", "momentum.L", "momentum.Px", "energy", "ee.vx", "ee.vy", "deflection[1]", "deflection[2]"]
    result = fmpy.simulate_fmu(fmu_path, fmi_type="CoSimulation", start_time=0.0, stop_time=5.0, output_interval=H,
                               output=names)
    rows = ref.simulate(ref.Params(), steps=500, h=H)
    worst = compare_with_reference(result, rows, names)
    assert max(worst.values()) < 1e-6, worst


def test_fmu_matches_an_independent_model_in_direct_mode_with_inputs(fmu_path):
    names = ["base.omega", "q[1]", "qd[2]", "theta_d_dot[1]", "k[1]", "energy", "momentum.L"]
    times = np.arange(0.0, 3.0 + H / 2, H)
    signal = np.zeros(len(times), dtype=[("time", np.float64), ("k_cmd[1]", np.float64), ("brake[1]", np.bool_),
                                         ("tau_d[2]", np.float64)])
    signal["time"] = times
    signal["k_cmd[1]"] = 3000.0 - 600.0 * (times > 2.05)
    signal["brake[1]"] = times > 2.2
    signal["tau_d[2]"] = 0.01 * np.sin(3 * times)

    def held(t):
        i = int(round(t / H))
        return {"k_cmd": [signal["k_cmd[1]"][i], 3000.0], "brake": [bool(signal["brake[1]"][i]), False],
                "tau_d": [0.0, signal["tau_d[2]"][i]]}

    result = fmpy.simulate_fmu(fmu_path, fmi_type="CoSimulation", start_time=0.0, stop_time=3.0, output_interval=H,
                               start_values={"stiffness_mode": 1}, input=signal, output=names)
    rows = ref.simulate(ref.Params(mode=1), steps=300, h=H, inputs=held)
    worst = compare_with_reference(result, rows, names)
    assert max(worst.values()) < 1e-6, worst
