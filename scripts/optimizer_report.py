#!/usr/bin/env python3
"""Writes docs/optimizer.md: CDEOLOC against DE/rand/1/bin and SciPy's differential_evolution on the suite.

    cargo build --release -p controller-svc && cargo build --release -p cdeoloc --examples
    .venv/bin/python scripts/optimizer_report.py > docs/optimizer.md

Every function of the suite (tests/python/optimizer_suite.py, held to the Rust one by tests/python/test_optimizer.py)
in 10 and 30 dimensions, 2,000 d evaluations per run (20,000 in 10-D: the budget of issue 11), seeds 0..10 for each
algorithm:
- CDEOLOC and DE/rand/1/bin through `controller-svc optimize-bench --json` (their benchmark settings:
  cdeoloc::benchmarks::Algorithm::benchmark_config);
- "CDEOLOC before": the same with first_level = parent, as before issue 11, to show what that fix did;
- "CDEOLOC + reseed": the same with reseed_on_cycle = true (off by default: it hurts the online controller);
- SciPy: differential_evolution, best1bin, polish off, popsize 10 (NP = 10 d) and maxiter 199, so that
  NP (maxiter + 1) = 2,000 d evaluations, its other settings default (optimizer_suite.run_scipy).
Then the issue's original cases at 20,000 evaluations. Progress goes to stderr. SCIPY_WORKERS (default 2) SciPy
runs go in parallel; the Rust runs use rayon over seeds.
"""

import datetime
import json
import multiprocessing
import os
import pathlib
import platform
import re
import subprocess
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests" / "python"))
import optimizer_suite as suite  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

SEEDS = 11
DIMS = (10, 30)
EVALS_PER_DIM = 2_000
POPSIZE = 10
BEFORE = {"first_level": "parent"}
RESEED = {"reseed_on_cycle": True}
# Values below this count as solved (0), as in the CEC competitions, when deciding who wins.
SOLVED = 1e-8
ORIGINAL_CASES = [("rosenbrock", 5), ("ackley", 10), ("sphere", 5), ("rastrigin", 10)]
ORIGINAL_EVALS = 20_000


def scipy_job(job):
    name, dim, budget, seed = job
    return job, suite.run_scipy(name, dim, budget, seed, popsize=POPSIZE)


def summary(values):
    return {
        "median": suite.quantile(values, 0.5),
        "q25": suite.quantile(values, 0.25),
        "q75": suite.quantile(values, 0.75),
    }


def fmt(x):
    if x == 0.0:
        return "0"
    if 1e-2 <= abs(x) < 1e4:
        return f"{x:.3g}"
    return f"{x:.2e}"


def cell(s, bold):
    text = f"{fmt(s['median'])} ({fmt(s['q25'])}-{fmt(s['q75'])})"
    return f"**{text}**" if bold else text


def clip(x):
    return 0.0 if x < SOLVED else x


def compare(a, b):
    """'win', 'loss' or 'tie' of median a against median b (lower is better; below SOLVED is 0)."""
    a, b = clip(a), clip(b)
    if a < b:
        return "win"
    if a > b:
        return "loss"
    return "tie"


def rust_row(name, dim, budget):
    now = suite.run_rust(name, dim, budget, SEEDS)
    before = suite.run_rust(name, dim, budget, SEEDS, cdeoloc_overrides=BEFORE, algorithm="cdeoloc")
    reseed = suite.run_rust(name, dim, budget, SEEDS, cdeoloc_overrides=RESEED, algorithm="cdeoloc")
    cdeoloc = next(r for r in now["results"] if r["algorithm"] == "CDEOLOC")
    de = next(r for r in now["results"] if r["algorithm"] != "CDEOLOC")
    return {
        "CDEOLOC": cdeoloc["best_per_seed"],
        "CDEOLOC + reseed": reseed["results"][0]["best_per_seed"],
        "CDEOLOC before": before["results"][0]["best_per_seed"],
        "DE/rand/1/bin": de["best_per_seed"],
    }


RULES = {"rule1 (S23/B3)": ({2, 3}, {3}), "rule2 (S1234/B4567)": ({1, 2, 3, 4}, {4, 5, 6, 7}),
         "rule3 (S2468/B1357)": ({2, 4, 6, 8}, {1, 3, 5, 7})}


def ca_cycles(side, survive, born, starts=200):
    """Random 50 % starts of the life-like automaton on a side x side torus (Moore neighbours), run until a state
    repeats: the longest transient, the longest period, and the mean number of cells dead all through the cycle."""
    rng = np.random.default_rng(side)
    transients, periods, frozen = [], [], []
    for _ in range(starts):
        state = tuple(int(v) for v in rng.integers(0, 2, side * side))
        seen, history = {}, []
        while state not in seen:
            seen[state] = len(history)
            history.append(state)
            nxt = []
            for cell in range(side * side):
                row, col = divmod(cell, side)
                live = sum(state[((row + dr) % side) * side + (col + dc) % side]
                           for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0))
                nxt.append(int(live in survive) if state[cell] else int(live in born))
            state = tuple(nxt)
        start = seen[state]
        cycle = history[start:]
        transients.append(start)
        periods.append(len(cycle))
        frozen.append(sum(1 for c in range(side * side) if not any(s[c] for s in cycle)))
    return max(transients), max(periods), float(np.mean(frozen))


def run_example(example, *args):
    path = suite.release_dir() / "examples" / example
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: `cargo build --release -p cdeoloc --examples`")
    return subprocess.run([str(path), *map(str, args)], check=True, capture_output=True, text=True).stdout


def diagnose(name, dim, evals, overrides):
    return run_example("diagnose", name, dim, evals, SEEDS, json.dumps(overrides))


def main():
    started = time.time()
    workers = int(os.environ.get("SCIPY_WORKERS", "2"))
    cases = [(name, dim, EVALS_PER_DIM * dim) for dim in DIMS for name in suite.FUNCTIONS]
    cases += [(name, dim, ORIGINAL_EVALS) for name, dim in ORIGINAL_CASES]
    cases = list(dict.fromkeys(cases))
    jobs = [(name, dim, budget, seed) for name, dim, budget in cases for seed in range(SEEDS)]
    results = {}
    for name, dim, budget in cases:
        print(f"rust {name} d={dim} ...", file=sys.stderr, flush=True)
        results[(name, dim, budget)] = rust_row(name, dim, budget)
    scipy_best = {}
    scipy_evals = {}
    with multiprocessing.Pool(workers) as pool:
        for done, ((name, dim, budget, seed), (best, nfev)) in enumerate(
                pool.imap_unordered(scipy_job, sorted(jobs, key=lambda j: -j[2])), 1):
            scipy_best.setdefault((name, dim, budget), {})[seed] = best
            scipy_evals.setdefault((name, dim, budget), []).append(nfev)
            if done % 20 == 0 or done == len(jobs):
                print(f"scipy {done}/{len(jobs)} ({time.time() - started:.0f} s)", file=sys.stderr, flush=True)
    for key in results:
        results[key]["SciPy best1bin"] = [scipy_best[key][s] for s in range(SEEDS)]

    algorithms = ["CDEOLOC", "CDEOLOC + reseed", "CDEOLOC before", "DE/rand/1/bin", "SciPy best1bin"]
    today = datetime.date.today().isoformat()
    out = []
    out.append("# CDEOLOC on its own: a benchmark suite against DE and SciPy\n")
    out.append(f"Generated on {today} by `.venv/bin/python scripts/optimizer_report.py > docs/optimizer.md` "
               f"(after `cargo build --release -p controller-svc` and `cargo build --release -p cdeoloc --examples`), in {time.time() - started:.0f} s on "
               f"{platform.machine()} with SciPy {scipy.__version__} and numpy {np.__version__}. "
               "Nothing on this page is typed by hand.\n")
    out.append("## Method\n")
    out.append(
        f"- Functions: the 12 of `cdeoloc::benchmarks` (their definitions, boxes and sources are in "
        "`cdeoloc/src/benchmarks/functions.rs`). The `rotated_*` ones are their base function of z = M (x - o), with "
        "M a Haar-random orthogonal matrix and o a shift in the inner 80 % of the box, both drawn from a SplitMix64 "
        "stream seeded with 1000 code + d (`cdeoloc/src/benchmarks/transform.rs`). "
        "`tests/python/test_optimizer.py` rebuilds every function, matrix and shift in numpy from that description "
        "and holds them to the Rust ones to 1e-12 at random points; SciPy optimises the numpy twins.\n"
        f"- Budget: {EVALS_PER_DIM:,} d objective evaluations per run (20,000 in 10-D, as in issue 11, and 60,000 in "
        "30-D), the same for every algorithm. Seeds 0..10 (11 runs) per algorithm, function and dimension. (The CEC "
        "suites allow 10,000 d; SciPy's Python loop makes that an hour or two here.)\n"
        "- CDEOLOC: `Algorithm::benchmark_config`, i.e. the crate's default settings (F0 = 0.3 with the adaptive "
        "schedule, rule 3, orthogonal crossover with factor analysis, opposition-based initialisation) on a 5 x 5 "
        "torus (NP = 25), Gmax sized so that the budget ends the run. \"CDEOLOC + reseed\" is the same with "
        f"`{RESEED}` (off by default, see below), \"CDEOLOC before\" with `{BEFORE}`, i.e. as it was before "
        "issue 11 (see the investigation below).\n"
        "- DE/rand/1/bin: our baseline, NP = 10 d, F = 0.5, CR = 0.9.\n"
        f"- SciPy: `scipy.optimize.differential_evolution(strategy='best1bin', polish=False, popsize={POPSIZE}, "
        "maxiter=199, tol=0, atol=0)`, other settings default (mutation dithered in [0.5, 1), recombination 0.7, "
        "Latin hypercube initialisation, immediate updating). SciPy evaluates popsize x d members at the start and "
        "as many per generation, so popsize 10 and maxiter 199 give exactly 10 d x 200 = 2,000 d evaluations; "
        "tol = atol = 0 stops it early only when every member has the same value.\n"
        "- Each cell: median of the best value found over the 11 seeds, with the 25th-75th percentiles (numpy's "
        "type 7) in brackets. Every function's minimum is 0, so the values are errors. The lowest median of a row "
        f"is bold; values below {SOLVED:g} count as 0 (solved) when comparing, as in the CEC competitions.\n")

    tally = {other: {"win": 0, "tie": 0, "loss": 0} for other in algorithms[1:]}
    for dim in DIMS:
        budget = EVALS_PER_DIM * dim
        out.append(f"## d = {dim}, {budget:,} evaluations\n")
        out.append("| function | separable | " + " | ".join(algorithms) + " |")
        out.append("|---|---|" + "---|" * len(algorithms))
        for name in suite.FUNCTIONS:
            row = results[(name, dim, budget)]
            stats = {a: summary(row[a]) for a in algorithms}
            best = min(clip(stats[a]["median"]) for a in algorithms)
            separable = "yes" if suite.FUNCTIONS[name][4] else "no"
            cells = [cell(stats[a], clip(stats[a]["median"]) == best) for a in algorithms]
            out.append(f"| {name} | {separable} | " + " | ".join(cells) + " |")
            for other in algorithms[1:]:
                tally[other][compare(stats["CDEOLOC"]["median"], stats[other]["median"])] += 1
        evals = [np.mean(scipy_evals[(name, dim, budget)]) for name in suite.FUNCTIONS]
        out.append(f"\nSciPy's mean evaluations per run: {min(evals):,.0f} to {max(evals):,.0f} "
                   f"(budget {budget:,}; fewer only where its population collapsed to one value).\n")

    out.append("## CDEOLOC's medians against each other algorithm's (both dimensions, 24 rows)\n")
    out.append("| against | CDEOLOC lower | tie (both below 1e-8, or equal) | CDEOLOC higher |")
    out.append("|---|---|---|---|")
    for other in algorithms[1:]:
        t = tally[other]
        out.append(f"| {other} | {t['win']} | {t['tie']} | {t['loss']} |")
    out.append("")

    out.append("## Why CDEOLOC lost, and what was a defect\n")
    out.append(
        "The tool: `Cdeoloc::set_tracing` records, per generation, the F used, the live cells, the evaluations per "
        "operator, the replacements by source and the population's spread; `cargo run --release -p cdeoloc "
        "--example diagnose -- FUNCTION DIM EVALS SEEDS [JSON overrides]` prints their medians over seeds. Every "
        "block below is that command's output, run by this script.\n")
    out.append("### 1. The cellular automaton freezes part of the population (a flaw; fixed as an option, off by default)\n")
    out.append(
        "The automaton is deterministic and the torus small, so from any start it falls into a cycle within a few "
        "generations, and the cells dead throughout the cycle never evolve again. Their members stay as "
        "opposition-based initialisation left them, far from the rest, and their live neighbours keep drawing them "
        "as mutation partners (the \"cells never alive\" and \"longest dead streak\" of the runs below). 200 random "
        "starts per rule and grid (computed by this script, independently of the Rust code, whose test "
        "`every_rule_cycles_within_a_few_generations_and_leaves_cells_dead_throughout` checks the same):\n")
    out.append("| grid | rule | longest transient | longest period | mean cells dead through the cycle |")
    out.append("|---|---|---|---|---|")
    for side in (4, 5):
        for rule, (survive, born) in RULES.items():
            transient, period, frozen = ca_cycles(side, survive, born)
            out.append(f"| {side} x {side} | {rule} | {transient} | {period} | {frozen:.1f} of {side * side} |")
    out.append(
        "\nThe empty grid is the cycle the code already handled (re-seed when every cell is dead). "
        "`reseed_on_cycle = true` re-seeds the grid at random when it returns to a state seen since it was last "
        "seeded (`cellular_automaton::StateHistory`); between re-seeds the grid follows the rules exactly. Held by "
        "`cdeoloc/tests/regressions.rs::every_cell_keeps_evolving_once_the_automaton_has_cycled`. On static "
        "functions it usually converges much faster (the \"CDEOLOC + reseed\" column), but not always (Rosenbrock "
        "below), and online it is harmful: the frozen cells' old members are the spread that lets a warm-started "
        "population follow a moving optimum, and without them the population collapses and stalls. The crate's "
        "moving-sphere tracking (`cargo run --release -p cdeoloc --example tracking`):\n")
    out.append("```\n" + run_example("tracking").strip() + "\n```\n")
    out.append(
        "In the closed loop (`cargo test --release -p controller-svc --test closed_loop -- --nocapture`) it made the "
        "soft-grasp policy worse too (see the issue-11 commit of `reseed_on_cycle`), so it is off by default.\n")
    out.append("### 2. The pure mutant was never a trial (a defect of reading; fixed)\n")
    out.append(
        "The paper's two levels stand for \"the mutation individual or the original individual, respectively\", "
        "so Taguchi's level 1, the whole of the array's first row, is the mutant. The code had it the other way: "
        "row 0 was the parent (not re-evaluated), and no row of L_Q(2^d) is all second level, so the full mutant "
        "V, the one trial that moves along a direction that is not a coordinate subspace, was never evaluated. "
        "`first_level = mutant` (default) evaluates all Q rows, the pure mutant first; `parent` keeps the old "
        "reading. Held by `the_pure_mutant_is_one_of_each_cells_trials` and, for the issue's case, "
        "`rosenbrock_5_at_20000_evaluations_beats_de_as_issue_11_asked`.\n")
    variants = [("before (first_level parent)", BEFORE),
                ("first_level parent, reseed_on_cycle on", {**BEFORE, **RESEED}),
                ("first_level mutant (the default now)", {}),
                ("first_level mutant, reseed_on_cycle on", RESEED)]
    for name, dim in (("rosenbrock", 5), ("ackley", 10)):
        for label, overrides in variants:
            out.append(f"{name}, d = {dim}, {ORIGINAL_EVALS:,} evaluations, {label}:\n")
            out.append("```\n" + diagnose(name, dim, ORIGINAL_EVALS, overrides).strip() + "\n```\n")
    out.append("### 3. The F schedule (not a defect)\n")
    out.append(
        "F = F0 2^lambda with lambda = exp(1 - Gmax / (Gmax + 1 - G)) falls from 2 F0 towards F0. The benchmark "
        "sizes Gmax for 35 % live cells, more generations than the budget affords at the live share measured (the \"live share\" above), so "
        "the run ends before F reaches F0 (the F line above). Sizing Gmax to the generations actually run, so that F "
        "does reach F0, made things worse; a larger F0 helps Rosenbrock and costs the separable Rastrigin. F0 = 0.3 "
        "was chosen for the controller's three-generation calls and is kept. Rosenbrock, d = 5:\n")
    default = diagnose("rosenbrock", 5, ORIGINAL_EVALS, {})
    afforded = int(re.search(r"generations run (\d+)", default).group(1))
    out.append("default:\n")
    out.append("```\n" + default.strip() + "\n```\n")
    for label, overrides in ((f"Gmax = {afforded}, the generations the budget affords", {"generations": afforded}),
                             ("F0 = 0.5", {"f0": 0.5}), ("constant F = 0.5", {"f0": 0.5, "f_schedule": "constant"})):
        out.append(f"{label}:\n")
        out.append("```\n" + diagnose("rosenbrock", 5, ORIGINAL_EVALS, overrides).strip() + "\n```\n")
    for label, overrides in (("Rastrigin, d = 10, default", {}), ("Rastrigin, d = 10, F0 = 0.5", {"f0": 0.5})):
        out.append(f"{label}:\n")
        out.append("```\n" + diagnose("rastrigin", 10, ORIGINAL_EVALS, overrides).strip() + "\n```\n")
    out.append("### 4. Where the budget goes (the algorithm)\n")
    out.append(
        "Each live cell spends Q evaluations a generation (Q = 16 in 10-D, 32 in 30-D) against one for DE, so "
        "CDEOLOC runs Q/2 times fewer generations. On a separable function that buys the best of all 2^d "
        "combinations through factor analysis; on a rotated one the mixed rows rarely win and the prediction is "
        "usually wrong, so most of the budget buys little. That is the orthogonal crossover itself, not a defect, "
        "and it is why DE and SciPy win the rotated ill-conditioned functions in 10-D (in 30-D, at this budget, no "
        "algorithm gets far on them). Rotated ellipsoid against plain "
        "ellipsoid, d = 10:\n")
    for name in ("ellipsoid", "rotated_ellipsoid"):
        out.append(f"{name}:\n")
        out.append("```\n" + diagnose(name, 10, ORIGINAL_EVALS, {}).strip() + "\n```\n")

    out.append(f"## The cases of issue 11, at {ORIGINAL_EVALS:,} evaluations\n")
    out.append("SciPy here: popsize chosen per case so that popsize x d x (maxiter + 1) = 20,000 "
               "(popsize 10, maxiter 399 in 5-D; popsize 10, maxiter 199 in 10-D, the same runs as the 10-D table).\n")
    out.append("| function | d | " + " | ".join(algorithms) + " |")
    out.append("|---|---|" + "---|" * len(algorithms))
    for name, dim in ORIGINAL_CASES:
        row = results[(name, dim, ORIGINAL_EVALS)]
        stats = {a: summary(row[a]) for a in algorithms}
        best = min(clip(stats[a]["median"]) for a in algorithms)
        cells = [cell(stats[a], clip(stats[a]["median"]) == best) for a in algorithms]
        out.append(f"| {name} | {dim} | " + " | ".join(cells) + " |")
    out.append("")
    print("\n".join(out))
    print(f"done in {time.time() - started:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
