#!/usr/bin/env bash
# The main job: the paper's scenario end to end. Builds the FMU and the binaries, spawns the
# controller on loopback, runs fixed stiffness against soft-grasp, and writes results/paper/
# (trajectories, summary.json, plots). The README's pictures are refreshed from it.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo xtask fmu
cargo build --release -p orchestrator -p controller-svc
bin="${CARGO_TARGET_DIR:-target}/release"
"$bin/orchestrator" compare scenarios/paper.toml "$@"
mkdir -p docs/img
cp results/paper/base.png results/paper/stiffness.png docs/img/
