#!/usr/bin/env bash
# Runs every cargo-fuzz target for SECONDS_PER_TARGET seconds (default 60), one after the other, each
# on a temporary copy of its committed corpus (fuzz/corpus/<target>), so that the checkout is never
# modified. Prints a summary line per target and exits non-zero if any target crashed, leaked or
# hung; the failing inputs are copied to fuzz/artifacts/<target>/ (ignored by git).
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET]
#   FUZZ_TARGETS="wire_json scenario" scripts/fuzz.sh 600     # some targets only
#   FUZZ_KEEP_CORPUS=/tmp/grown scripts/fuzz.sh 900           # keep the grown corpora there
#
# Each target explores without a sanitizer, at speed (the address sanitizer made every target 3-8x
# slower; docs/fuzzing.md). The targets that drive the FMU's C ABI through raw pointers
# (FUZZ_SANITIZED, default "fmu_state fmi_calls") then run every input of their grown corpus once
# more under the address sanitizer, so that a memory error an input causes is still caught.
#
# The fuzz builds have target dirs of their own, ${CARGO_TARGET_DIR:-target}/fuzz (address
# sanitizer) and .../fuzz-fast (none), so that they do not invalidate the normal release build.
# See docs/fuzzing.md.
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_PER_TARGET="${1:-60}"
TARGETS="${FUZZ_TARGETS:-wire_bincode wire_json scenario fmu_state fmi_calls}"
SANITIZED="${FUZZ_SANITIZED:-fmu_state fmi_calls}"
CARGO_FUZZ_VERSION="0.13.1"
# A single input that runs longer than this is reported as a hang.
PER_INPUT_TIMEOUT_S="${FUZZ_TIMEOUT_S:-20}"

# cargo-fuzz needs nightly compiler flags (-Zsanitizer=address); the stable toolchain accepts
# them with RUSTC_BOOTSTRAP=1.
export RUSTC_BOOTSTRAP=1
FUZZ_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}/fuzz"
mkdir -p "$FUZZ_TARGET_DIR"
FUZZ_TARGET_DIR="$(cd "$FUZZ_TARGET_DIR" && pwd)"

if ! cargo fuzz --version 2>/dev/null | grep -q "$CARGO_FUZZ_VERSION"; then
    echo "fuzz: installing cargo-fuzz $CARGO_FUZZ_VERSION"
    cargo install cargo-fuzz --version "$CARGO_FUZZ_VERSION" --locked
fi

FAST_TARGET_DIR="$FUZZ_TARGET_DIR-fast"
mkdir -p "$FAST_TARGET_DIR"
build_start=$(date +%s)
cargo fuzz build --fuzz-dir fuzz --target-dir "$FAST_TARGET_DIR" --codegen-units 16 -s none
cargo fuzz build --fuzz-dir fuzz --target-dir "$FUZZ_TARGET_DIR" --codegen-units 16
echo "fuzz: build took $(( $(date +%s) - build_start )) s"
host="$(rustc -vV | sed -n 's/^host: //p')"
bin_dir="$FAST_TARGET_DIR/$host/release"
asan_dir="$FUZZ_TARGET_DIR/$host/release"

work="$(mktemp -d "${TMPDIR:-/tmp}/vsj-fuzz.XXXXXX")"
trap 'rm -rf "$work"' EXIT

failed=()
summary=()
for target in $TARGETS; do
    corpus="$work/corpus/$target"
    artifacts="$work/artifacts/$target"
    mkdir -p "$corpus" "$artifacts"
    if [ -d "fuzz/corpus/$target" ]; then
        cp -r "fuzz/corpus/$target/." "$corpus/"
    fi
    seeds=$(find "$corpus" -type f | wc -l)
    log="$work/$target.log"
    echo "fuzz: $target for $SECONDS_PER_TARGET s ($seeds seeds)"
    status=0
    started=$(date +%s)
    "$bin_dir/$target" "$corpus" \
        -max_total_time="$SECONDS_PER_TARGET" \
        -timeout="$PER_INPUT_TIMEOUT_S" \
        -rss_limit_mb=2048 \
        -print_final_stats=1 \
        -artifact_prefix="$artifacts/" >"$log" 2>&1 || status=$?
    elapsed=$(( $(date +%s) - started ))
    final_stat() { sed -n "s/^stat::$1: *//p" "$log" | tail -1; }
    execs="$(final_stat number_of_executed_units)"
    per_s="$(final_stat average_exec_per_sec)"
    new_units="$(final_stat new_units_added)"
    features="$(grep -oE ' ft: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+' || true)"
    coverage="$(grep -oE ' cov: [0-9]+' "$log" | tail -1 | grep -oE '[0-9]+' || true)"
    replay=""
    if [ "$status" -eq 0 ] && [[ " $SANITIZED " == *" $target "* ]]; then
        # every input of the grown corpus once, under the address sanitizer
        inputs=$(find "$corpus" -type f | wc -l)
        "$asan_dir/$target" "$corpus" -runs=0 -timeout="$PER_INPUT_TIMEOUT_S" -rss_limit_mb=2048 \
            -artifact_prefix="$artifacts/" >"$log.asan" 2>&1 || status=$?
        replay="  asan replay of $inputs inputs: $([ "$status" -eq 0 ] && echo ok || echo FAILED)"
        if [ "$status" -ne 0 ]; then cat "$log.asan" >>"$log"; fi
    fi
    crashes=$(find "$artifacts" -type f | wc -l)
    line=$(printf '%-13s %6s s  execs %10s  execs/s %6s  cov %5s  features %6s  new %5s  crashes %s' \
        "$target" "$elapsed" "${execs:-?}" "${per_s:-?}" "${coverage:-?}" "${features:-?}" \
        "${new_units:-?}" "$crashes")
    line="$line$replay"
    summary+=("$line")
    echo "$line"
    if [ "$status" -ne 0 ] || [ "$crashes" -ne 0 ]; then
        failed+=("$target")
        echo "fuzz: $target FAILED (exit $status); the end of its log:"
        grep -E "ERROR|SUMMARY|panicked|Test unit written" "$log" | head -20 || true
        tail -40 "$log"
        mkdir -p "fuzz/artifacts/$target"
        cp -r "$artifacts/." "fuzz/artifacts/$target/" 2>/dev/null || true
        echo "fuzz: reproduce with: RUSTC_BOOTSTRAP=1 cargo fuzz run --fuzz-dir fuzz $target fuzz/artifacts/$target/<file>"
    fi
    if [ -n "${FUZZ_KEEP_CORPUS:-}" ]; then
        mkdir -p "$FUZZ_KEEP_CORPUS/$target"
        cp -r "$corpus/." "$FUZZ_KEEP_CORPUS/$target/"
    fi
done

echo "fuzz: summary"
printf '  %s\n' "${summary[@]}"
if [ "${#failed[@]}" -ne 0 ]; then
    echo "fuzz: FAILED: ${failed[*]}"
    exit 1
fi
echo "fuzz: no crash, leak or hang"
