#!/usr/bin/env bash
# The main job: the paper's scenario end to end (see README, "Quick start").
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo xtask fmu
.venv/bin/fmpy validate target/fmu/vsj_space_manipulator.fmu
.venv/bin/python scripts/paper_scenario.py "$@"
