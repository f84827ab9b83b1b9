"""The controller FMU (target/fmu/vsj_controller.fmu) under fmpy, black-box (issue 13, half 2):

- fmpy's validator and fmutool's checker find no problem;
- examples/two_fmus_with_fmpy.py, plant and controller FMUs in lockstep under fmpy's low-level API, gives the
  trajectory.csv of `orchestrator compare scenarios/paper.toml` for fixed and soft-grasp to 1e-12, with the policy
  embedded and with the zenoh transport to a controller-svc started here;
- bad input is refused with fmi2Error and a log line naming the problem, and the instance works on;
- a controller lost mid-run makes doStep fail within the timeout, with a log line, and freeing the instance returns.

controller-svc is started on a free loopback port and stopped by its PID by the test that started it.
"""

import pathlib
import shutil
import signal
import subprocess
import sys
import time

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from test_examples import (ROOT, SCENARIO, binary, endpoint, free_port, max_abs_difference, read_csv, started)

sys.path.insert(0, str(ROOT / "examples"))
import two_fmus_with_fmpy as two  # noqa: E402

CONTROLLER = ROOT / "target" / "fmu" / "vsj_controller.fmu"
PLANT = ROOT / "target" / "fmu" / "vsj_space_manipulator.fmu"
CASES = ["fixed", "soft-grasp"]


@pytest.fixture(scope="module", autouse=True)
def _fmus():
    for fmu in (CONTROLLER, PLANT):
        if not fmu.is_file():
            pytest.fail(f"{fmu} is missing: run `cargo xtask fmu` first", pytrace=False)


@pytest.fixture(scope="module")
def scenario():
    import tomllib
    with open(SCENARIO, "rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="module")
def orchestrator_runs(tmp_path_factory):
    """`orchestrator compare scenarios/paper.toml`: {case: trajectory}."""
    out = tmp_path_factory.mktemp("compare")
    cmd = [binary("orchestrator"), "compare", str(SCENARIO), "--no-plots", "--out", str(out)]
    done = subprocess.run(cmd, cwd=ROOT, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, f"{' '.join(cmd)} failed:\n{done.stdout}\n{done.stderr}"
    return {case: read_csv(out / case / "trajectory.csv") for case in CASES}


def two_fmus(tmp_path, *args):
    out = tmp_path / "trajectory.csv"
    assert two.main(["--out", str(out), *args]) == 0
    return read_csv(out)


def test_fmpy_validate_finds_no_problems():
    assert validate_fmu(str(CONTROLLER)) == []
    cli = subprocess.run([str(pathlib.Path(sys.executable).with_name("fmpy")), "validate", str(CONTROLLER)],
                         capture_output=True, text=True)
    assert cli.returncode == 0, cli.stdout + cli.stderr


def test_fmutool_check_passes():
    fmutool = shutil.which("fmutool") or str(pathlib.Path(sys.executable).with_name("fmutool"))
    out = subprocess.run([fmutool, "-input", str(CONTROLLER), "-check"], capture_output=True, text=True)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert "No semantic error" in text and "ERROR" not in text, text


def assert_same(ours, theirs, label):
    assert ours[0] == theirs[0], f"{label}: the columns differ"
    assert len(ours[1]) == len(theirs[1]) == 501
    worst, where = max_abs_difference(ours, theirs, theirs[0])
    print(f"{label}: two FMUs under fmpy vs orchestrator compare: max |diff| = {worst:.3g}"
          + (f" at {where}" if where else ""))
    assert worst <= 1e-12, (label, where)


@pytest.mark.parametrize("policy", CASES)
def test_two_fmus_embedded_match_the_orchestrator(tmp_path, orchestrator_runs, policy):
    ours = two_fmus(tmp_path, "--policy", policy)
    assert_same(ours, orchestrator_runs[policy], f"{policy}, embedded")
    # the run exercised the controller: soft-grasp moves the stiffness after the impact, fixed holds it
    header, rows = ours
    k = header.index("cmd.k_cmd[1]")
    after = [r[k] for r in rows[210:500]]
    if policy == "fixed":
        assert set(after) == {3000.0}
    else:
        assert min(after) < 2900.0


def settings_file(tmp_path, scenario):
    path = tmp_path / "settings.toml"
    path.write_text(two.toml_text(scenario["controller"]["settings"]))
    return path


@pytest.mark.parametrize("policy", CASES)
def test_two_fmus_over_zenoh_match_the_orchestrator(tmp_path, orchestrator_runs, scenario, policy):
    port = free_port()
    args = [binary("controller-svc"), "--listen", endpoint(port), "--policy", policy,
            "--config", settings_file(tmp_path, scenario)]
    with started(args, "controller-svc") as svc:
        svc.wait_for("stderr", "serving")
        ours = two_fmus(tmp_path, "--transport", "zenoh", "--endpoint", endpoint(port), "--run", "fmu-test")
    assert_same(ours, orchestrator_runs[policy], f"{policy}, zenoh")


def controller_slave(log):
    return two.Slave(str(CONTROLLER), "controller", log=log)


def errors(log):
    return [m for status, _, m in log if status >= 3]


def initialized(c, scenario, policy="fixed"):
    """Resets `c` and brings it to Step Mode with `policy`, embedded."""
    c.fmu.reset()
    two.configure(c, scenario, policy, "embedded", {})
    c.fmu.setupExperiment(startTime=0.0, stopTime=5.0)
    c.fmu.enterInitializationMode()
    c.fmu.exitInitializationMode()


def refused(log, needle, call, *args, **kwargs):
    """`call` fails with fmi2Error and an error log line containing `needle`."""
    before = len(errors(log))
    with pytest.raises(FMICallException):
        call(*args, **kwargs)
    new = errors(log)[before:]
    assert any(needle in m for m in new), (needle, new)


def test_bad_input_is_refused_and_the_instance_works_on(scenario):
    """Each refusal is fmi2Error with a log line saying what is wrong; the instance is then in FMI's error state,
    and after fmi2Reset it runs as new."""
    log = []
    c = controller_slave(log)
    try:
        c.instantiate()
        refused(log, '"magic"', c.set_strings, {"policy": "magic"})
        c.fmu.reset()
        refused(log, "carrier-pigeon", c.set_strings, {"transport": "carrier-pigeon"})
        c.fmu.reset()
        two.configure(c, scenario, "fixed", "embedded", {})
        c.fmu.setupExperiment(startTime=0.0, stopTime=5.0)
        refused(log, "illegal call sequence", c.fmu.doStep, currentCommunicationPoint=0.0, communicationStepSize=0.01)
        initialized(c, scenario)
        refused(log, "q[1]", c.fmu.setReal, [c.vars["q[1]"].valueReference], [float("nan")])
        initialized(c, scenario)
        refused(log, "step = 0.01", c.fmu.doStep, currentCommunicationPoint=0.0, communicationStepSize=0.02)
        initialized(c, scenario)
        refused(log, "but the FMU is at t = 0", c.fmu.doStep, currentCommunicationPoint=0.5,
                communicationStepSize=0.01)
        initialized(c, scenario)
        c.write({"q[1]": 0.0, "contact": 1.0})
        assert c.read([c.vars["k_cmd[1]"]]) == [3000.0]
        # an input changed after the point's command was read: the command cannot be taken back
        refused(log, "q[1] changed after the command", c.write, {"q[1]": 0.5})
        # after a reset the instance runs as new: the fixed policy holds k = 3000 and brakes on contact
        initialized(c, scenario)
        for k in range(3):
            c.write({"q[1]": 0.0, "contact": 1.0 if k > 0 else 0.0})
            tau, brake, k_cmd = c.read([c.vars["tau_d[1]"], c.vars["brake[1]"], c.vars["k_cmd[1]"]])
            assert (tau, brake, k_cmd) == (0.0, 1.0 if k > 0 else 0.0, 3000.0)
            c.fmu.doStep(currentCommunicationPoint=0.01 * k, communicationStepSize=0.01)
        c.fmu.terminate()
    finally:
        c.free()


def test_each_slave_keeps_its_own_log_and_a_freed_one_leaves_fmpy_logging_safe():
    """fmpy's native logger proxy holds one callback for the process: the example registers one dispatcher, so
    each instance's messages reach its own log, and after both are freed and collected an FMU on fmpy's default
    callbacks still logs through the proxy (with a callback per Slave this called freed memory: a segfault)."""
    import gc
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    a_log, b_log = [], []
    a, b = two.Slave(str(CONTROLLER), "a", log=a_log), two.Slave(str(PLANT), "b", log=b_log)
    try:
        a.instantiate()
        b.instantiate()
        refused(a_log, "illegal call sequence", a.fmu.doStep, currentCommunicationPoint=0.0, communicationStepSize=0.01)
        assert not errors(b_log), b_log
        refused(b_log, "", b.fmu.doStep, currentCommunicationPoint=0.0, communicationStepSize=0.01)
        assert len(errors(a_log)) == 1, a_log
    finally:
        a.free()
        b.free()
    del a, b
    gc.collect()
    md = read_model_description(str(CONTROLLER))
    unzipped = extract(str(CONTROLLER))
    try:
        c = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="default-callbacks")
        c.instantiate()
        with pytest.raises(FMICallException):
            c.doStep(0.0, 0.01)  # logs an error through fmpy's proxy
        c.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)


def test_no_controller_fails_initialization_within_the_wait(scenario):
    log = []
    c = controller_slave(log)
    try:
        c.instantiate()
        two.configure(c, scenario, "fixed", "zenoh",
                      {"endpoint": endpoint(free_port()), "run": "nobody", "encoding": "bincode", "timeout_ms": 300})
        c.fmu.setInteger([c.vars["zenoh.wait_ms"].valueReference], [500])
        c.fmu.setupExperiment(startTime=0.0, stopTime=5.0)
        c.fmu.enterInitializationMode()
        began = time.monotonic()
        with pytest.raises(FMICallException):
            c.fmu.exitInitializationMode()
        waited = time.monotonic() - began
        print(f"no controller: exitInitializationMode failed after {waited:.2f} s (zenoh.wait_ms = 500)")
        assert waited < 5.0
        assert errors(log), log
    finally:
        c.free()


@pytest.mark.parametrize("fault", ["killed", "stuck"])
def test_a_lost_controller_fails_the_step_within_the_timeout(tmp_path, scenario, fault):
    """killed: SIGKILL, its liveliness token goes with its connection; stuck: SIGSTOP, the link stays up and only
    the reply timeout ends the wait."""
    log = []
    port = free_port()
    args = [binary("controller-svc"), "--listen", endpoint(port), "--policy", "fixed",
            "--config", settings_file(tmp_path, scenario)]
    c = controller_slave(log)
    try:
        with started(args, "controller-svc") as svc:
            svc.wait_for("stderr", "serving")
            c.instantiate()
            two.configure(c, scenario, "fixed", "zenoh",
                          {"endpoint": endpoint(port), "run": "lost", "encoding": "json", "timeout_ms": 500})
            c.fmu.setupExperiment(startTime=0.0, stopTime=5.0)
            c.fmu.enterInitializationMode()
            c.fmu.exitInitializationMode()
            for k in range(3):
                c.write({"q[1]": 0.001 * k})
                assert c.read([c.vars["k_cmd[1]"]]) == [3000.0]
                c.fmu.doStep(currentCommunicationPoint=0.01 * k, communicationStepSize=0.01)
            if fault == "killed":
                svc.p.kill()  # by PID: the controller dies, no goodbye
                svc.p.wait(5)
            else:
                svc.p.send_signal(signal.SIGSTOP)
            try:
                c.write({"q[1]": 0.003})
                began = time.monotonic()
                with pytest.raises(FMICallException):
                    c.read([c.vars["k_cmd[1]"]])
                failed_after = time.monotonic() - began
            finally:
                if fault == "stuck":
                    svc.p.send_signal(signal.SIGCONT)
        print(f"{fault} controller: the step failed after {failed_after:.2f} s (zenoh.timeout_ms = 500)")
        assert failed_after < 0.5 + 2.0, "nothing hangs past the timeout"
        assert errors(log), log
        print("log:", errors(log)[-1])
    finally:
        began = time.monotonic()
        c.free()
        print(f"freeInstance took {time.monotonic() - began:.2f} s")
