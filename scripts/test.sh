#!/usr/bin/env bash
# Every test: builds and packages both FMUs, the SSP archive (ssp/vsj_system.ssp) and the test FMUs of tests/fmus (other models, FMI 2.0
# and 3.0), runs the Rust tests (unit, integration, the fmi-crate importer, benches in test mode),
# the Python tests (fmpy, fmutool, independent model), and every fuzz target for FUZZ_SECONDS (60)
# seconds (docs/fuzzing.md).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo xtask fmu
cargo xtask ssp
cargo xtask test-fmus
cargo test --release --workspace --all-targets
.venv/bin/python -m pytest -q tests/python
scripts/fuzz.sh "${FUZZ_SECONDS:-60}"
