#!/usr/bin/env bash
# Every test: builds and packages the FMU, runs the Rust tests (unit, integration, the fmi-crate
# importer, benches in test mode) and the Python tests (fmpy, fmutool, independent model).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo xtask fmu
cargo test --release --workspace --all-targets
.venv/bin/python -m pytest -q tests/python
