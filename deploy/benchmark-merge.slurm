#!/usr/bin/env bash
# The merge of deploy/benchmark.slurm's shards (docs/benchmark.md); submit it with
# --dependency=afterok:<array job id>. It refuses a missing, repeated or unfinished shard, so a
# shard that failed is resubmitted (it resumes) and the merge run again.
#SBATCH --job-name=vsj-benchmark-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=results/slurm/%x-%j.log
set -euo pipefail

SHARDS="${SHARDS:-8}"
OUT="${OUT:-results/benchmark-held-out}"
BIN="${BIN:-target/release}"

SHARD_DIRS=()
for i in $(seq 0 $((SHARDS - 1))); do SHARD_DIRS+=("$OUT/shard-$i"); done
"$BIN/orchestrator" merge "${SHARD_DIRS[@]}" --out "$OUT/merged"
