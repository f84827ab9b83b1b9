#!/usr/bin/env python3
"""Simulate the space-manipulator FMU alone with fmpy: the same run as `orchestrator run --controller none`.

The scenario file (default scenarios/paper.toml) gives the FMU path, the experiment (the paper's 5 s at
0.01 s steps) and the start-value overrides of its ``[parameters]`` table (``stiffness_mode = 1``, direct mode,
and the impact F = (30, 40) N at t = 2 s for 0.1 s). The FMU is driven exactly as the orchestrator drives it:
instantiate, set the overrides by variable name, setupExperiment(start, stop), initialise, then at each
communication point ``t_k = start + k * step`` read every output and ``doStep(t_k, step)``. No input is set, so
the inputs keep their start values (tau_d = tau_r = 0, brake off, k_cmd = 3000).

The CSV has a ``time`` column and one column per FMU output under its FMU name, in model order (Booleans as
0/1), one row per communication point including both ends: the same columns as the orchestrator's
trajectory.csv without the ``cmd.*`` ones. Numbers are written in shortest round-trip form.

    python examples/simulate_with_fmpy.py --out results/fmpy/trajectory.csv
"""

import argparse
import csv
import os
import pathlib
import shutil
import sys
import tomllib

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ROOT = pathlib.Path(__file__).resolve().parents[1]


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default=str(ROOT / "scenarios" / "paper.toml"),
                   help="scenario TOML (default: scenarios/paper.toml)")
    p.add_argument("--fmu", default=None,
                   help="the FMU (default: the scenario's [fmu] path, relative to the repository root)")
    p.add_argument("--out", default="trajectory_fmpy.csv", help="CSV to write (default trajectory_fmpy.csv)")
    return p.parse_args(argv)


def set_start_values(fmu, variables, parameters):
    """Applies ``{name: value}`` overrides by variable name, typed by the model description."""
    for name, value in parameters.items():
        if name not in variables:
            raise SystemExit(f"the FMU has no variable {name!r}")
        v = variables[name]
        if v.type == "Real":
            fmu.setReal([v.valueReference], [float(value)])
        elif v.type in ("Integer", "Enumeration"):
            if isinstance(value, bool) or not isinstance(value, int):
                raise SystemExit(f"{name} is {v.type}, but the scenario gives {value!r}")
            fmu.setInteger([v.valueReference], [value])
        elif v.type == "Boolean":
            if not isinstance(value, bool):
                raise SystemExit(f"{name} is Boolean, but the scenario gives {value!r}")
            fmu.setBoolean([v.valueReference], [value])
        else:
            raise SystemExit(f"{name} has type {v.type}, which cannot be overridden")


def simulate(fmu_path, experiment, parameters):
    """Runs the FMU; returns (column names, rows)."""
    md = read_model_description(fmu_path)
    variables = {v.name: v for v in md.modelVariables}
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    reals = [(i, v.valueReference) for i, v in enumerate(outputs) if v.type != "Boolean"]
    bools = [(i, v.valueReference) for i, v in enumerate(outputs) if v.type == "Boolean"]
    start, stop, step = float(experiment.get("start", 0.0)), float(experiment["stop"]), float(experiment["step"])
    steps = round((stop - start) / step)
    unzipdir = extract(fmu_path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="fmpy")
    rows = []
    try:
        fmu.instantiate()
        set_start_values(fmu, variables, parameters)
        fmu.setupExperiment(startTime=start, stopTime=stop)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        values = [0.0] * len(outputs)
        for k in range(steps + 1):
            t = start + k * step
            for (slot, _), x in zip(reals, fmu.getReal([vr for _, vr in reals])):
                values[slot] = x
            for (slot, _), b in zip(bools, fmu.getBoolean([vr for _, vr in bools])):
                values[slot] = 1.0 if b else 0.0
            rows.append([t] + values)
            if k == steps:
                break
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)
    return ["time"] + [v.name for v in outputs], rows


def main(argv=None):
    args = parse_args(argv)
    with open(args.scenario, "rb") as f:
        scenario = tomllib.load(f)
    # As in the orchestrator, a relative fmu.path is relative to the scenario file's directory.
    fmu_path = args.fmu or str(pathlib.Path(args.scenario).resolve().parent / scenario["fmu"]["path"])
    if not os.path.exists(fmu_path):
        print(f"simulate_with_fmpy: {fmu_path} is missing (build it with `cargo xtask fmu`)", file=sys.stderr)
        return 1
    names, rows = simulate(fmu_path, scenario["experiment"], scenario.get("parameters", {}))
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        w.writerows([repr(float(x)) for x in row] for row in rows)
    print(f"{len(rows)} rows x {len(names)} columns in {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
