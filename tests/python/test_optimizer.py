"""The optimiser benchmark from Python (issue 11, item 8).

- The Rust suite and its numpy twin (optimizer_suite.py) are the same functions: same list, boxes and flags; the
  same rotation matrices and shifts, rebuilt here from the documented seed; the same values at random points, to a
  relative 1e-12.
- A reduced comparison (3 seeds, d = 10 and 30, 1,000 d evaluations) of CDEOLOC, DE/rand/1/bin and SciPy's
  differential_evolution (best1bin, no polishing, the same budget) asserts what docs/optimizer.md shows in full and
  what a regression of either fix of issue 11 would break.

Needs `cargo build --release -p controller-svc` (or $CARGO_TARGET_DIR/release).
"""

import functools

import numpy as np
import pytest

import optimizer_suite as suite

DIMS = (10, 30)


@pytest.fixture(scope="module", autouse=True)
def _binary():
    try:
        suite.controller_svc()
    except FileNotFoundError as error:
        pytest.fail(str(error), pytrace=False)


def test_suite_lists_the_same_functions_as_rust():
    rust = {entry["name"]: entry for entry in suite.rust_suite()}
    assert sorted(rust) == sorted(suite.FUNCTIONS)
    for name, (code, _, interval, rotated, separable) in suite.FUNCTIONS.items():
        entry = rust[name]
        assert (entry["code"], tuple(entry["interval"]), entry["rotated"], entry["separable"]) == (
            code, interval, rotated, separable), name


@pytest.mark.parametrize("dim", (1, 2) + DIMS)
@pytest.mark.parametrize("name", sorted(suite.FUNCTIONS))
def test_rust_and_numpy_definitions_agree_to_1e_12(name, dim):
    problem = suite.Problem(name, dim)
    lo, hi = problem.bounds[0]
    rng = np.random.default_rng(dim * 100 + suite.FUNCTIONS[name][0])
    points = list(rng.uniform(lo, hi, size=(40, dim)))
    points += list(rng.uniform(lo / 1000, hi / 1000, size=(5, dim)))  # near the centre
    points.append(np.full(dim, lo))
    points.append(np.full(dim, hi))
    rust = suite.rust_definition(name, dim, points)
    assert rust["dim"] == dim and rust["bounds"]["lo"] == [lo] * dim and rust["bounds"]["hi"] == [hi] * dim
    if problem.rotation is None:
        assert rust["rotation"] is None and rust["shift"] is None
    else:
        rotation = np.array(rust["rotation"])
        assert np.max(np.abs(rotation - problem.rotation)) <= 1e-12
        assert np.max(np.abs(rotation @ rotation.T - np.eye(dim))) <= 1e-12
        assert np.max(np.abs(np.array(rust["shift"]) - problem.shift)) <= 1e-12
    # Rust echoes the points as it parsed them; the values are compared at exactly those points.
    for x, value in zip(rust["points"], rust["values"]):
        expected = problem(np.array(x))
        assert abs(value - expected) <= 1e-12 * max(1.0, abs(expected)), (name, dim, x, value, expected)
    assert len(rust["values"]) == len(points)
    # The optimum is 0 in both.
    assert problem(np.array(rust["optimum"])) == 0.0


def test_a_malformed_points_file_is_refused_with_its_reason(tmp_path):
    import subprocess

    bad = tmp_path / "points.json"
    bad.write_text("[[1.0, 2.0], [3.0]]")
    run = subprocess.run([suite.controller_svc(), "optimize-bench", "--function", "sphere", "--dim", "2",
                          "--points", str(bad)], capture_output=True, text=True)
    assert run.returncode != 0
    assert "point 1 has 1 components, expected 2" in run.stderr


REDUCED_SEEDS = 3


@functools.lru_cache(maxsize=None)
def reduced(name, dim):
    budget = 1_000 * dim
    rust = suite.run_rust(name, dim, budget, REDUCED_SEEDS)
    before = suite.run_rust(name, dim, budget, REDUCED_SEEDS, algorithm="cdeoloc",
                            cdeoloc_overrides={"first_level": "parent"})
    scipy_runs = [suite.run_scipy(name, dim, budget, seed) for seed in range(REDUCED_SEEDS)]
    assert all(nfev == budget for _, nfev in scipy_runs), scipy_runs
    for report in rust["results"] + before["results"]:
        assert report["mean_evaluations"] == budget and report["eval_budget"] == budget
    median = lambda values: float(np.median(values))  # noqa: E731
    return {
        "cdeoloc": median(rust["results"][0]["best_per_seed"]),
        "de": median(rust["results"][1]["best_per_seed"]),
        "before": median(before["results"][0]["best_per_seed"]),
        "scipy": median([best for best, _ in scipy_runs]),
    }


@pytest.mark.parametrize("dim", DIMS)
def test_factor_analysis_still_solves_separable_rastrigin_where_de_and_scipy_do_not(dim):
    m = reduced("rastrigin", dim)
    assert m["cdeoloc"] < 1e-2 * min(m["de"], m["scipy"]), m


@pytest.mark.parametrize("dim", DIMS)
def test_the_pure_mutant_still_pays_on_a_rotated_function(dim):
    # first_level = parent (before issue 11) never tries the full mutant, the one trial that is not confined to a
    # coordinate subspace; on the rotated ellipsoid it ends about 3 times worse at this budget.
    m = reduced("rotated_ellipsoid", dim)
    assert m["cdeoloc"] < 0.5 * m["before"], m


@pytest.mark.parametrize("dim, factor", ((10, 2.0), (30, 1.0)))
def test_non_separable_rosenbrock_stays_in_range_of_de_and_scipy(dim, factor):
    # In 10-D SciPy's best1bin is ahead at this budget; in 30-D CDEOLOC is ahead of both (docs/optimizer.md has the
    # full runs). A CDEOLOC that loses the valley again fails here.
    m = reduced("rosenbrock", dim)
    assert m["cdeoloc"] < factor * min(m["de"], m["scipy"]), m
