#!/usr/bin/env python3
"""The ratio tables of docs/motor-policies.md, from the outputs of the two commands there.

    python3 scripts/motor_tables.py compare results/paper-motor-policies/summary.json
    python3 scripts/motor_tables.py benchmark results/benchmark-held-out-motor/benchmark.csv
    python3 scripts/motor_tables.py tails results/benchmark-held-out-motor/benchmark.json

`compare`: each policy's metrics on the one scenario, as ratios to fixed, to softest and to
motor-bang-bang (the `cases` of `orchestrator compare`'s summary.json).

`benchmark`: per policy, the median over the scenarios of the per-scenario ratio of each metric to
fixed, to softest and to motor-bang-bang (each ratio taken within one scenario, as benchmark.json
does for fixed), and the share of scenarios where the policy's metric is below the reference's.
Failed runs (a non-empty `error`) are left out, and so is a scenario where a reference failed.

`tails`: per policy and metric, the median ratio to fixed with its 95 % interval, q90, the worst
scenario and the share of scenarios worse than fixed, as `orchestrator benchmark` computed them
(benchmark.json's `ratio_to_fixed` and `tails`).

Standard library only; prints Markdown.
"""

import csv
import json
import statistics
import sys

METRICS = ["base_rate_p2p", "joint_rate_rms", "residual_base_osc", "peak_base_rate"]
REFERENCES = ["fixed", "softest", "motor-bang-bang"]


def table(rows):
    """rows: (policy, {metric: {reference: text}}) -> Markdown."""
    out = ["| policy | " + " | ".join(f"`{m}` / fixed, / softest, / bang-bang" for m in METRICS) + " |"]
    out.append("|---" * (len(METRICS) + 1) + "|")
    for policy, cells in rows:
        out.append(
            f"| `{policy}` | "
            + " | ".join(" / ".join(cells[m][r] for r in REFERENCES) for m in METRICS)
            + " |"
        )
    return "\n".join(out)


def compare(path):
    cases = json.load(open(path))["cases"]
    missing = [r for r in REFERENCES if r not in cases]
    if missing:
        sys.exit(f"{path}: the compare lacks the reference case(s) {missing}")
    rows = []
    for policy, metrics in cases.items():
        cells = {
            m: {r: f"{metrics[m] / cases[r][m]:.3f}" for r in REFERENCES} for m in METRICS
        }
        rows.append((policy, cells))
    print(table(rows))
    print()
    print("| policy | " + " | ".join(f"`{m}`" for m in METRICS) + " |")
    print("|---" * (len(METRICS) + 1) + "|")
    for policy, metrics in cases.items():
        print(f"| `{policy}` | " + " | ".join(f"{metrics[m]:.4g}" for m in METRICS) + " |")


def benchmark(path):
    by_scenario = {}
    order = []
    for row in csv.DictReader(open(path)):
        if row["policy"] not in order:
            order.append(row["policy"])
        if row.get("error"):
            continue
        by_scenario.setdefault(row["scenario"], {})[row["policy"]] = {
            m: float(row[m]) for m in METRICS
        }
    missing = [r for r in REFERENCES if r not in order]
    if missing:
        sys.exit(f"{path}: the benchmark lacks the reference policy(ies) {missing}")
    rows, wins = [], []
    for policy in order:
        cells, win = {}, {}
        for m in METRICS:
            cells[m], win[m] = {}, {}
            for r in REFERENCES:
                pairs = [
                    (runs[policy][m], runs[r][m])
                    for runs in by_scenario.values()
                    if policy in runs and r in runs and runs[r][m] > 0
                ]
                ratios = [a / b for a, b in pairs]
                cells[m][r] = f"{statistics.median(ratios):.3f}" if ratios else "-"
                below = sum(1.0 if a < b else 0.5 if a == b else 0.0 for a, b in pairs)
                win[m][r] = f"{below / len(pairs):.2f}" if pairs else "-"
        rows.append((policy, cells))
        wins.append((policy, win))
    runs = {p: sum(1 for s in by_scenario.values() if p in s) for p in order}
    print(f"Scenarios with a run: {len(by_scenario)}; runs per policy: {runs}")
    print()
    print("Median of the per-scenario ratio:")
    print()
    print(table(rows))
    print()
    print("Share of scenarios where the policy's metric is lower (ties count 1/2):")
    print()
    print(table(wins))


def tails(path):
    with open(path) as f:
        policies = json.load(f)["policies"]
    shown = [m for m in METRICS[:2]]
    out = ["| policy | " + " | ".join(f"`{m}` / fixed: median [95 %]; q90; worst; worse than fixed" for m in shown) + " |"]
    out.append("|---" * (len(shown) + 1) + "|")
    for policy, p in policies.items():
        if policy == "fixed":
            continue
        cells = []
        for m in shown:
            r, t = p["ratio_to_fixed"][m], p["tails"][m]
            cells.append(f"{r['median']:.3f} [{r['lo']:.3f}, {r['hi']:.3f}]; {t['q90']:.3f}; "
                         f"{t['worst']:.3f}; {100 * t['share_worse']:.1f} %")
        out.append(f"| `{policy}` | " + " | ".join(cells) + " |")
    print("\n".join(out))


if __name__ == "__main__":
    commands = {"compare": compare, "benchmark": benchmark, "tails": tails}
    if len(sys.argv) != 3 or sys.argv[1] not in commands:
        sys.exit(__doc__)
    commands[sys.argv[1]](sys.argv[2])
