#!/usr/bin/env python3
"""Runs each FMU given through `orchestrator info`, `orchestrator run --controller none` and
fmpy.simulate_fmu, each with the FMU's default experiment (start, stop rounded to whole steps, and
stepSize, or 1/100 of the span), and prints one line per FMU: the recorded outputs, the rows, whether
the two trajectories agree bit for bit and, if not, their largest difference. Outputs the orchestrator
does not record (String, Binary, arrays) are named from its warnings.

    python tests/fmus/compare_with_fmpy.py target/fmu/tests/*.fmu

The exit status is the number of FMUs that failed or differ. The orchestrator binary is
$CARGO_TARGET_DIR/release/orchestrator (default target/release/orchestrator).
"""

import csv
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
import fmpy
from fmpy import read_model_description

ROOT = pathlib.Path(__file__).resolve().parents[2]


def orchestrator():
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR") or ROOT / "target")
    if not target.is_absolute():
        target = ROOT / target
    return str(target / "release" / "orchestrator")


def experiment(fmu):
    de = read_model_description(fmu).defaultExperiment
    start = float(de.startTime) if de and de.startTime is not None else 0.0
    stop = float(de.stopTime) if de and de.stopTime is not None else start + 1.0
    step = float(de.stepSize) if de and de.stepSize else (stop - start) / 100
    steps = round((stop - start) / step)
    return start, start + steps * step, step


def compare(fmu, work):
    """One line about `fmu`, and whether it passed."""
    env = {**os.environ, "RUST_BACKTRACE": "0"}
    info = subprocess.run([orchestrator(), "info", fmu], capture_output=True, text=True, env=env)
    if info.returncode:
        return f"info failed: {info.stderr.strip().splitlines()[-1]}", False
    start, stop, step = experiment(fmu)
    name = pathlib.Path(fmu).stem
    scenario = work / f"{name}.toml"
    # [connections] connects nothing: these FMUs have none of the plant's variables
    scenario.write_text(f'[experiment]\nstart = {start!r}\nstop = {stop!r}\nstep = {step!r}\n\n'
                        f'[fmu]\npath = "{pathlib.Path(fmu).resolve()}"\n\n'
                        '[connections]\ncontact = ""\n[connections.state]\n[connections.command]\n')
    out = work / name
    run = subprocess.run([orchestrator(), "run", str(scenario), "--controller", "none", "--no-plots",
                          "--out", str(out)], capture_output=True, text=True, env=env)
    skipped = [line.split("output ", 1)[1].split(" is not recorded")[0]
               for line in run.stderr.splitlines() if "is not recorded" in line]
    if run.returncode:
        cause = [line.strip() for line in run.stderr.splitlines() if line.strip()][-1]
        return f"run failed: {cause}", False
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, ours = rows[0], np.array([[float(x) for x in r] for r in rows[1:]])
    result = fmpy.simulate_fmu(fmu, fmi_type="CoSimulation", start_time=start, stop_time=stop,
                               output_interval=step, output=header[1:])
    theirs = np.column_stack([result[h].astype(np.float64) for h in header])
    same = theirs.shape == ours.shape and np.array_equal(theirs, ours)
    text = f"{len(header) - 1} outputs, {len(ours)} rows, step {step}: "
    text += "bit for bit" if same else (
        f"DIFFER, max |diff| {np.max(np.abs(theirs - ours)):.3g}" if theirs.shape == ours.shape
        else f"DIFFER in shape {ours.shape} vs fmpy {theirs.shape}")
    if skipped:
        text += f" (not recorded: {', '.join(skipped)})"
    return text, same


def main(fmus):
    failures = 0
    width = max((len(pathlib.Path(f).name) for f in fmus), default=0)
    with tempfile.TemporaryDirectory() as work:
        for fmu in fmus:
            try:
                text, ok = compare(fmu, pathlib.Path(work))
            except Exception as e:  # fmpy's refusal of an FMU is a result too
                text, ok = f"fmpy failed: {e}", False
            failures += not ok
            print(f"{pathlib.Path(fmu).name:<{width}}  {text}")
    return failures


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
