#!/usr/bin/env bash
# The held-out benchmark as a Slurm array job, one task per shard; deploy/benchmark-merge.slurm
# merges once every task has succeeded (docs/benchmark.md):
#
#   mkdir -p results/slurm
#   jid=$(sbatch --parsable deploy/benchmark.slurm)            # 8 shards of benchmarks/held-out.toml
#   sbatch --dependency=afterok:$jid deploy/benchmark-merge.slurm
#
# For N shards: SHARDS=N sbatch --array=0-$((N-1)) ..., and SHARDS=N for the merge.
#
# Run from a checkout that holds the built binaries (cargo build --release -p orchestrator -p
# controller-svc) and the FMU (cargo xtask fmu), on a file system every node sees. Each task
# spawns its own controller pool on loopback, one member per allocated CPU, so tasks share
# nothing but the output directory. A task that dies (preemption, time limit) is resumed by
# resubmitting it: it skips every run it has recorded.
#SBATCH --job-name=vsj-benchmark
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --output=results/slurm/%x-%A_%a.log
set -euo pipefail

SUITE="${SUITE:-benchmarks/held-out.toml}"
SHARDS="${SHARDS:-8}"
OUT="${OUT:-results/benchmark-held-out}"
BIN="${BIN:-target/release}"

# CARGO_TARGET_DIR, if set at build time, holds the binaries; the orchestrator finds
# controller-svc beside itself, or through VSJ_CONTROLLER_SVC.
"$BIN/orchestrator" benchmark "$SUITE" \
    --shard "${SLURM_ARRAY_TASK_ID}/${SHARDS}" \
    --workers "${SLURM_CPUS_PER_TASK:-1}" \
    --out "$OUT/shard-${SLURM_ARRAY_TASK_ID}"
