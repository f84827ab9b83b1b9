"""ssp/vsj_system.ssp (`cargo xtask ssp`: SSP 1.0, plant + controller FMUs, the paper scenario's parameter set) under two
SSP masters from PyPI, libcosim (libcosimpy) and Ecos (ecospy), against `orchestrator compare scenarios/paper.toml`.

Both masters are Jacobi: they step every FMU, then pass the outputs on. The controller FMU computes its command from
the inputs of the point it is read at, and outputs the previous command until an input arrives, so under a Jacobi
master the plant gets at t_k the command computed from the state at t_(k-1): a one-step command delay (and zero
commands over the first step). This test measures the difference that delay makes against the orchestrator's
lockstep trajectory (printed with -s) and holds it to the bounds stated in the README; and for the fixed policy it
checks that the delay is the whole difference: the plant, driven under fmpy by the orchestrator's own commands one
step later, gives the masters' trajectory to 1e-9. Soft-grasp's optimiser sees the delayed state and so chooses other
stiffnesses as well.

    .venv/bin/python -m pytest -s tests/python/test_ssp.py
"""

import math
import subprocess
import zipfile

import pytest
from lxml import etree
from fmpy.ssp.ssd import validate_tree

from test_examples import ROOT, SCENARIO, binary, read_csv

SSP = ROOT / "ssp" / "vsj_system.ssp"
STEPS = 500
H = 0.01
SIGNALS = ["base.omega", "base.theta", "q[1]", "q[2]", "qd[1]", "qd[2]", "k[1]", "k[2]"]


@pytest.fixture(scope="module", autouse=True)
def _ssp():
    if not SSP.is_file():
        pytest.fail(f"{SSP} is missing: run `cargo xtask fmu && cargo xtask ssp`", pytrace=False)


@pytest.fixture(scope="module")
def orchestrator_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    cmd = [binary("orchestrator"), "compare", str(SCENARIO), "--no-plots", "--out", str(out)]
    done = subprocess.run(cmd, cwd=ROOT, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return {case: read_csv(out / case / "trajectory.csv") for case in ("fixed", "soft-grasp")}


def test_the_ssd_is_valid_ssp_1_0():
    with zipfile.ZipFile(SSP) as z:
        names = set(z.namelist())
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    assert {"SystemStructure.ssd", "resources/vsj_space_manipulator.fmu", "resources/vsj_controller.fmu"} <= names
    validate_tree(root, "SystemStructureDescription.xsd")  # fmpy's copy of the SSP 1.0 schema; raises if invalid
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    connections = root.findall(".//ssd:Connection", ns)
    # SPEC section 3: PlantState for n = 2 is 14 scalars and 10 vectors of 2; with contact 35 in, 8 commands out
    assert len(connections) == 35 + 8
    assert all(c.get("startConnector") == c.get("endConnector") for c in connections)


def run_libcosim(policy):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    ex = CosimExecution.from_ssp_file(ssp_path=str(SSP), step_size=int(round(H * 1e9)))
    plant, controller = (ex.slave_index_from_instance_name(n) for n in ("plant", "controller"))
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(plant)}
    policy_ref = {v.name.decode(): v.reference for v in ex.slave_variables(controller)}["policy"]
    ex.string_initial_value(controller, policy_ref, policy)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    rows = []
    for _ in range(STEPS):
        ex.step(1)
        # the plant's outputs after a step are its state at the new time, whatever the connections did
        rows.append(observer.last_real_values(plant, [refs[s] for s in SIGNALS]))
    return rows


def run_ecos(policy):
    from ecospy import EcosSimulation
    sim = EcosSimulation(ssp_path=str(SSP), step_size=H)
    try:
        sim.init(parameter_set=policy)  # the SSD's parameter set of this case
        assert sim.get_string("controller::policy") == policy
        rows = []
        for _ in range(STEPS):
            sim.step()
            rows.append([sim.get_real(f"plant::{s}") for s in SIGNALS])
        sim.terminate()
        return rows
    finally:
        sim.free()


def difference(rows, trajectory):
    """{signal: max |master - orchestrator|} over t = 0.01 .. 5."""
    header, ref = trajectory
    return {s: max(abs(r[i] - ref[k + 1][header.index(s)]) for k, r in enumerate(rows))
            for i, s in enumerate(SIGNALS)}


def delayed_plant(trajectory):
    """The plant alone under fmpy, driven at t_k by the orchestrator's command of t_(k-1), and over the first step by
    the command of t_0 (both masters pass the outputs once in Initialization Mode, where the controller FMU outputs
    the command its inputs then would get)."""
    import tomllib
    import two_fmus_with_fmpy as two
    with open(SCENARIO, "rb") as f:
        scenario = tomllib.load(f)
    header, ref = trajectory
    plant = two.Slave(str(ROOT / "target" / "fmu" / "vsj_space_manipulator.fmu"), "plant")
    commands = [h[len("cmd."):] for h in header if h.startswith("cmd.") and h[len("cmd."):] in plant.vars
                and plant.vars[h[len("cmd."):]].causality == "input"]
    out = [plant.vars[s] for s in SIGNALS]
    rows = []
    try:
        plant.instantiate()
        two.set_start_values(plant.fmu, plant.vars, scenario["parameters"])
        plant.fmu.setupExperiment(startTime=0.0, stopTime=5.0)
        plant.fmu.enterInitializationMode()
        plant.fmu.exitInitializationMode()
        for k in range(STEPS):
            plant.write({c: ref[max(k - 1, 0)][header.index("cmd." + c)] for c in commands})
            plant.fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
            rows.append(plant.read(out))
        plant.fmu.terminate()
    finally:
        plant.free()
    return rows


# measured with this test; the README quotes them ("Use with another master")
BOUNDS = {"fixed": {"base.omega": 2e-4, "k[1]": 0.0, "k[2]": 0.0}, "soft-grasp": {"base.omega": 0.1}}


@pytest.mark.parametrize("master", ["libcosim", "ecos"])
@pytest.mark.parametrize("policy", ["fixed", "soft-grasp"])
def test_ssp_masters_run_the_system_with_a_one_step_command_delay(orchestrator_runs, master, policy):
    rows = (run_libcosim if master == "libcosim" else run_ecos)(policy)
    assert len(rows) == STEPS and all(math.isfinite(x) for r in rows for x in r)
    ours = difference(rows, orchestrator_runs[policy])
    print(f"{master}, {policy}: max |{master} - orchestrator| = "
          + ", ".join(f"{s} {d:.3g}" for s, d in ours.items()))
    header, ref = orchestrator_runs[policy]
    scale = max(abs(r[header.index("base.omega")]) for r in ref if r[0] >= 2.0)
    omega = SIGNALS.index("base.omega")
    peak = max(abs(r[omega]) for r in rows[199:])
    print(f"  peak |base.omega| for t >= 2 s: {master} {peak:.4g}, orchestrator {scale:.4g} rad/s")
    # the difference is the one-step delay: the plant driven by the orchestrator's commands one step late
    delayed = delayed_plant(orchestrator_runs[policy])
    worst = max(abs(a - b) for r, d in zip(rows, delayed) for a, b in zip(r, d))
    print(f"  max |{master} - plant with the orchestrator's commands one step late| = {worst:.3g}")
    if policy == "fixed":
        # the fixed policy's commands are the orchestrator's one step late: the delay is all there is
        assert worst <= 1e-9
    # soft-grasp's CDEOLOC chooses its stiffness from the (delayed) state it sees, so its choices differ too: the
    # difference is measured and bounded, not explained by the delayed commands alone
    # the delay leaves the soft grasp's effect: its peak base rate after the impact within 5 % of the lockstep one
    assert abs(peak - scale) <= 0.05 * scale
    for signal, bound in BOUNDS[policy].items():
        assert ours[signal] <= bound, (signal, ours[signal])
