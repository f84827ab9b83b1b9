#!/usr/bin/env python3
"""Close the loop with two FMUs under fmpy's low-level API: the plant (vsj_space_manipulator.fmu) and the controller
(vsj_controller.fmu), stepped in lockstep exactly as `orchestrator run` steps the plant and controller-svc.

At each communication point ``t_k = start + k * step``:
  1. read every plant output (and record it);
  2. set every controller input from the plant output of the same name (``base.omega``, ``q[1]``, ..., ``contact``);
  3. read the controller's outputs: the command, computed from those inputs (direct feedthrough);
  4. set the plant inputs of the same names (``tau_d[i]``, ``brake[i]``, ``tau_r[i]``, ``k_cmd[i]``);
  5. ``doStep(t_k, step)`` on both.

The scenario (default scenarios/paper.toml) gives the experiment, the plant's start values (``[parameters]``) and the
controller's settings (``[controller.settings]``, handed to the FMU's ``settings`` parameter as TOML, as the
orchestrator hands them to controller-svc as its ``--config``). ``--policy`` picks the policy (default: the
scenario's). With ``--transport zenoh`` the controller FMU queries a running controller instead
(``controller-svc --listen tcp/127.0.0.1:7447 --policy fixed --config settings.toml``), and ``--policy`` and the
settings are that controller's business.

The CSV has the columns of the orchestrator's trajectory.csv: ``time``, every plant output, then ``cmd.<output>`` for
each controller output; the last row, at the stop time, has empty command cells, since no command is computed there.

    python examples/two_fmus_with_fmpy.py --policy fixed --out results/two-fmus/fixed/trajectory.csv
"""

import argparse
import csv
from ctypes import byref, c_void_p
import pathlib
import shutil
import sys
import tomllib

from fmpy import extract, read_model_description
from fmpy.logging import addLoggerProxy
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from simulate_with_fmpy import set_start_values  # noqa: E402  (the same start-value handling as the plant alone)

ROOT = pathlib.Path(__file__).resolve().parents[1]
FMU_DIR = ROOT / "target" / "fmu"


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper.toml"), help="scenario TOML")
    p.add_argument("--plant", default=None, help="the plant FMU (default: the scenario's [fmu] path)")
    p.add_argument("--controller", default=str(FMU_DIR / "vsj_controller.fmu"), help="the controller FMU")
    p.add_argument("--policy", default=None, help="the policy (default: the scenario's [controller] policy)")
    p.add_argument("--transport", default="embedded", choices=["embedded", "zenoh"])
    p.add_argument("--endpoint", default="tcp/127.0.0.1:7447", help="zenoh: where the controller listens")
    p.add_argument("--run", default="default", help="zenoh: the run id")
    p.add_argument("--encoding", default="bincode", choices=["bincode", "json"], help="zenoh: the encoding")
    p.add_argument("--timeout-ms", type=int, default=2000, help="zenoh: the wait for each reply")
    p.add_argument("--out", default="trajectory_two_fmus.csv", help="CSV to write")
    return p.parse_args(argv)


def toml_text(table, prefix=""):
    """TOML text of a table of scalars and subtables (what a scenario's [controller.settings] holds)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise SystemExit(f"settings value {v!r} cannot be written as TOML here")

    lines = [f"{k} = {value(v)}" for k, v in table.items() if not isinstance(v, dict)]
    for k, v in table.items():
        if isinstance(v, dict):
            name = f"{prefix}{k}"
            lines += ["", f"[{name}]", toml_text(v, name + ".")]
    return "\n".join(lines).strip() + "\n"


# The FMUs' logger is variadic ("%s", message), so fmpy's native proxy formats it before calling
# Python. That proxy holds ONE Python callback for the whole process (fmpy/logging/logging.c:
# `static fmi2CallbackLogger s_logger`, replaced by every addLoggerProxy call). A callback per
# Slave would route every FMU's messages to the last Slave made, and once that Slave is collected
# any later FMU that logs through the proxy (fmpy's default callbacks included) calls freed memory.
# So one callback lives as long as the module, registered once, and dispatches on the
# componentEnvironment each Slave passes at instantiation.
_LOGS = {}  # componentEnvironment -> (the Slave's log list, its instance name)


def _dispatch(env, instance, status, category, message):
    text = message.decode("utf-8", "replace")
    name = instance.decode("utf-8", "replace") if instance else "?"
    entry = _LOGS.get(env or 0)
    if entry is not None:
        entry[0].append((status, category.decode("utf-8", "replace") if category else "", text))
    print(f"[{name}] {text}", file=sys.stderr)


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)
_PROXY = fmi2CallbackFunctions()
_PROXY.logger = _LOGGER
addLoggerProxy(byref(_PROXY))  # now _PROXY.logger is the native proxy, which calls _dispatch
_NEXT_ENV = [0]


class Slave:
    """One FMU under fmpy's low-level API, with its variables by name."""

    def __init__(self, path, name, log=None):
        """`log`: a list that receives every log message of the FMU as (status, category, message)."""
        self.md = read_model_description(path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.unzipdir = extract(path)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]
        self.inputs = [v for v in self.md.modelVariables if v.causality == "input"]
        self.log = [] if log is None else log
        _NEXT_ENV[0] += 1
        self.env = _NEXT_ENV[0]
        _LOGS[self.env] = (self.log, name)
        self.callbacks = fmi2CallbackFunctions()
        # the callbacks are kept on self: ctypes must not collect them while the FMU may call them
        self.callbacks.logger = _PROXY.logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks.componentEnvironment = c_void_p(self.env)

    def instantiate(self):
        self.fmu.instantiate(callbacks=self.callbacks)

    def read(self, variables):
        """The values of `variables`, in order; Booleans as 0.0/1.0."""
        reals = [v for v in variables if v.type == "Real"]
        bools = [v for v in variables if v.type == "Boolean"]
        got = dict(zip((v.name for v in reals), self.fmu.getReal([v.valueReference for v in reals])))
        got.update(zip((v.name for v in bools),
                       (1.0 if b else 0.0 for b in self.fmu.getBoolean([v.valueReference for v in bools]))))
        return [got[v.name] for v in variables]

    def write(self, values):
        """Sets `{name: value}` on the inputs of those names (Booleans from 0.0/1.0)."""
        reals = [(self.vars[n].valueReference, x) for n, x in values.items() if self.vars[n].type == "Real"]
        bools = [(self.vars[n].valueReference, x != 0.0) for n, x in values.items() if self.vars[n].type == "Boolean"]
        if reals:
            self.fmu.setReal([vr for vr, _ in reals], [x for _, x in reals])
        if bools:
            self.fmu.setBoolean([vr for vr, _ in bools], [b for _, b in bools])

    def set_strings(self, values):
        for name, text in values.items():
            self.fmu.setString([self.vars[name].valueReference], [text])

    def free(self):
        self.fmu.freeInstance()
        _LOGS.pop(self.env, None)
        shutil.rmtree(self.unzipdir, ignore_errors=True)


def configure(controller, scenario, policy, transport, zenoh):
    """Sets the controller FMU's parameters: the policy and its settings, the step, the transport."""
    settings = scenario.get("controller", {}).get("settings", {})
    controller.set_strings({"transport": transport, "policy": policy, "settings": toml_text(settings)})
    controller.fmu.setReal([controller.vars["step"].valueReference], [float(scenario["experiment"]["step"])])
    if transport == "zenoh":
        controller.set_strings({"zenoh.endpoint": zenoh["endpoint"], "zenoh.run": zenoh["run"],
                                "zenoh.encoding": zenoh["encoding"]})
        controller.fmu.setInteger([controller.vars["zenoh.timeout_ms"].valueReference], [zenoh["timeout_ms"]])


def simulate(plant_path, controller_path, scenario, policy, transport, zenoh):
    """Runs the closed loop; returns (column names, rows), rows with None for the empty command cells."""
    experiment = scenario["experiment"]
    start, stop, step = float(experiment.get("start", 0.0)), float(experiment["stop"]), float(experiment["step"])
    steps = round((stop - start) / step)
    plant, controller = Slave(plant_path, "plant"), Slave(controller_path, "controller")
    # every controller input reads the plant output of its name; every controller output that names a plant
    # input drives it
    missing = [v.name for v in controller.inputs if v.name not in plant.vars]
    if missing:
        raise SystemExit(f"the plant has no outputs {missing}")
    drives = [v.name for v in controller.outputs if v.name in plant.vars and plant.vars[v.name].causality == "input"]
    plant_index = {v.name: i for i, v in enumerate(plant.outputs)}
    rows = []
    try:
        plant.instantiate()
        controller.instantiate()
        set_start_values(plant.fmu, plant.vars, scenario.get("parameters", {}))
        configure(controller, scenario, policy, transport, zenoh)
        for fmu in (plant.fmu, controller.fmu):
            fmu.setupExperiment(startTime=start, stopTime=stop)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        for k in range(steps + 1):
            t = start + k * step
            state = plant.read(plant.outputs)
            if k == steps:
                rows.append([t] + state + [None] * len(controller.outputs))
                break
            controller.write({v.name: state[plant_index[v.name]] for v in controller.inputs})
            command = controller.read(controller.outputs)
            rows.append([t] + state + command)
            by_name = dict(zip((v.name for v in controller.outputs), command))
            plant.write({name: by_name[name] for name in drives})
            plant.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            controller.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
        plant.fmu.terminate()
        controller.fmu.terminate()
    finally:
        plant.free()
        controller.free()
    names = ["time"] + [v.name for v in plant.outputs] + [f"cmd.{v.name}" for v in controller.outputs]
    return names, rows


def main(argv=None):
    args = parse_args(argv)
    with open(args.scenario, "rb") as f:
        scenario = tomllib.load(f)
    # A relative [fmu] path is relative to the scenario file, as in the orchestrator.
    plant_path = pathlib.Path(args.plant or pathlib.Path(args.scenario).resolve().parent / scenario["fmu"]["path"])
    for path in (plant_path, pathlib.Path(args.controller)):
        if not path.exists():
            print(f"two_fmus_with_fmpy: {path} is missing (build both with `cargo xtask fmu`)", file=sys.stderr)
            return 1
    policy = args.policy or scenario.get("controller", {}).get("policy", "soft-grasp")
    zenoh = {"endpoint": args.endpoint, "run": args.run, "encoding": args.encoding, "timeout_ms": args.timeout_ms}
    names, rows = simulate(str(plant_path), args.controller, scenario, policy, args.transport, zenoh)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        w.writerows(["" if x is None else repr(float(x)) for x in row] for row in rows)
    print(f"{len(rows)} rows x {len(names)} columns in {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
