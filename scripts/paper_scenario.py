"""The paper's scenario on the plant FMU alone (no controller yet: the orchestrator and the
Zenoh controller come with issue 4). Simulates 5 s with 0.01 s communication steps under fmpy,
then writes results/paper/plant-only/trajectory.csv and summary.json with the SPEC section 5 metrics."""

import json
import pathlib
import sys

import numpy as np
import fmpy

ROOT = pathlib.Path(__file__).resolve().parents[1]
FMU = ROOT / "target" / "fmu" / "vsj_space_manipulator.fmu"
OUT = ROOT / "results" / "paper" / "plant-only"
T0, DURATION, STOP = 2.0, 0.1, 5.0


def metrics(r):
    t = r["time"]
    omega = r["base.omega"]
    last = t >= STOP - 1.0 - 1e-9
    after = t >= T0 + DURATION - 1e-9
    qd = np.concatenate([r["qd[1]"][last], r["qd[2]"][last]])
    k = np.stack([r["k[1]"], r["k[2]"]])
    return {
        "peak_base_rate": float(np.max(np.abs(omega[t >= T0 - 1e-9]))),
        "base_rate_p2p": float(np.ptp(omega[after])),
        "residual_base_osc": float(np.std(omega[last])),
        "joint_rate_rms": float(np.sqrt(np.mean(qd ** 2))),
        "max_stiffness_rate": float(np.max(np.abs(np.diff(k, axis=1)) / np.diff(t))),
    }


def main():
    model = fmpy.read_model_description(str(FMU))
    outputs = [v.name for v in model.modelVariables if v.causality == "output"]
    result = fmpy.simulate_fmu(str(FMU), fmi_type="CoSimulation", start_time=0.0, stop_time=STOP,
                               output_interval=0.01, output=outputs)
    OUT.mkdir(parents=True, exist_ok=True)
    names = result.dtype.names
    with open(OUT / "trajectory.csv", "w") as f:
        f.write(",".join(names) + "\n")
        for row in result:
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    summary = {"cases": {"plant-only": metrics(result)}}
    (OUT / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    print(f"wrote {OUT / 'trajectory.csv'} ({len(result)} rows) and {OUT / 'summary.json'}")


if __name__ == "__main__":
    sys.exit(main())
