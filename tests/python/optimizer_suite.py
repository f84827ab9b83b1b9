"""The optimiser benchmark suite in numpy, written from its definition (cdeoloc/src/benchmarks), not from Rust output,
and the two ways of running it: SciPy's differential_evolution in this process, and CDEOLOC and DE/rand/1/bin
through `controller-svc optimize-bench --json`.

test_optimizer.py holds every function here to the Rust one (values at random points, rotation matrices and shifts,
to 1e-12); scripts/optimizer_report.py builds docs/optimizer.md from the three runners.

The seeded transform z = M (x - o) of the rotated functions, as documented in cdeoloc/src/benchmarks/transform.rs:
SplitMix64 from seed 1000 code + d; a uniform is the top 53 bits times 2^-53; a normal is Box-Muller's cosine
branch; M is the Q factor of a d x d Gaussian matrix (filled row by row) by modified Gram-Schmidt over its columns,
done twice; then one uniform per component gives o_j = 0.8 (lo + u (hi - lo)).
"""

import json
import math
import os
import pathlib
import subprocess
import tempfile

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
MASK64 = (1 << 64) - 1


class SplitMix64:
    def __init__(self, seed):
        self.state = seed & MASK64

    def next_u64(self):
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK64
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
        return z ^ (z >> 31)

    def uniform(self):
        return (self.next_u64() >> 11) * (1.0 / (1 << 53))

    def normal(self):
        u1 = self.uniform()
        u2 = self.uniform()
        return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)


def _dot(a, b):
    total = 0.0
    for x, y in zip(a, b):
        total += x * y
    return total


def random_rotation(dim, stream):
    """Haar-random orthogonal matrix, row-major, in plain Python floats (the same operation order as Rust)."""
    normals = [[stream.normal() for _ in range(dim)] for _ in range(dim)]
    columns = [[normals[i][k] for i in range(dim)] for k in range(dim)]
    for k in range(dim):
        for _ in range(2):
            for i in range(k):
                projection = _dot(columns[i], columns[k])
                columns[k] = [c - projection * q for c, q in zip(columns[k], columns[i])]
        norm = math.sqrt(_dot(columns[k], columns[k]))
        columns[k] = [c / norm for c in columns[k]]
    return np.array([[columns[k][i] for k in range(dim)] for i in range(dim)])


def sphere(z):
    return float(np.sum(z * z))


def ellipsoid(z):
    d = len(z)
    weights = 10.0 ** (6.0 * np.arange(d) / max(d - 1, 1))
    return float(np.sum(weights * z * z))


def schwefel_1_2(z):
    return float(np.sum(np.cumsum(z) ** 2))


def bent_cigar(z):
    return float(z[0] ** 2 + 1e6 * np.sum(z[1:] ** 2))


def rosenbrock(z):
    if len(z) == 1:
        return float((1.0 - z[0]) ** 2)
    return float(np.sum(100.0 * (z[1:] - z[:-1] ** 2) ** 2 + (1.0 - z[:-1]) ** 2))


def rastrigin(z):
    return float(np.sum(z * z + 10.0 * (1.0 - np.cos(2.0 * np.pi * z))))


def ackley(z):
    d = len(z)
    radius = math.sqrt(float(np.sum(z * z)) / d)
    mean_cos = float(np.sum(np.cos(2.0 * np.pi * z))) / d
    return -20.0 * math.expm1(-0.2 * radius) - math.e * math.expm1(mean_cos - 1.0)


def griewank(z):
    i = np.arange(1, len(z) + 1)
    return float(np.sum(z * z) / 4000.0 - np.prod(np.cos(z / np.sqrt(i))) + 1.0)


# name: (code, base function, interval, rotated, separable)
FUNCTIONS = {
    "sphere": (1, sphere, (-5.12, 5.12), False, True),
    "ellipsoid": (2, ellipsoid, (-100.0, 100.0), False, True),
    "rotated_ellipsoid": (3, ellipsoid, (-100.0, 100.0), True, False),
    "schwefel_1_2": (4, schwefel_1_2, (-100.0, 100.0), False, False),
    "rosenbrock": (5, rosenbrock, (-2.048, 2.048), False, False),
    "rastrigin": (6, rastrigin, (-5.12, 5.12), False, True),
    "rotated_rastrigin": (7, rastrigin, (-5.12, 5.12), True, False),
    "ackley": (8, ackley, (-32.768, 32.768), False, True),
    "rotated_ackley": (9, ackley, (-32.768, 32.768), True, False),
    "griewank": (10, griewank, (-600.0, 600.0), False, False),
    "rotated_griewank": (11, griewank, (-600.0, 600.0), True, False),
    "rotated_bent_cigar": (12, bent_cigar, (-100.0, 100.0), True, False),
}


class Problem:
    """One suite function in `dim` dimensions, callable on a point."""

    def __init__(self, name, dim):
        code, base, (lo, hi), rotated, separable = FUNCTIONS[name]
        self.name, self.dim, self.base, self.separable = name, dim, base, separable
        self.bounds = [(lo, hi)] * dim
        self.rotation = self.shift = None
        if rotated:
            stream = SplitMix64(1000 * code + dim)
            self.rotation = random_rotation(dim, stream)
            self.shift = np.array([0.8 * (lo + stream.uniform() * (hi - lo)) for _ in range(dim)])

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        if self.rotation is None:
            return self.base(x)
        return self.base(self.rotation @ (x - self.shift))


def scipy_budget(dim, budget, popsize):
    """SciPy's maxiter for `budget` evaluations: it evaluates popsize * dim members at start and as many per
    generation, so budget = popsize * dim * (maxiter + 1) exactly (refused otherwise)."""
    members = popsize * dim
    if budget % members != 0 or budget // members < 2:
        raise ValueError(f"budget {budget} is not a multiple (>= 2) of popsize * dim = {members}")
    return budget // members - 1


def run_scipy(name, dim, budget, seed, popsize=10):
    """SciPy's differential_evolution, best1bin, no polishing, `budget` evaluations; its defaults otherwise
    (mutation dithered in [0.5, 1), recombination 0.7, Latin hypercube init, immediate updating). tol = atol = 0 so
    that only a fully collapsed population (all energies equal) stops it early. Returns (best, evaluations)."""
    from scipy.optimize import differential_evolution

    problem = Problem(name, dim)
    result = differential_evolution(
        problem,
        problem.bounds,
        strategy="best1bin",
        popsize=popsize,
        maxiter=scipy_budget(dim, budget, popsize),
        tol=0.0,
        atol=0.0,
        polish=False,
        rng=np.random.default_rng(seed),
    )
    return float(result.fun), int(result.nfev)


def release_dir():
    target = os.environ.get("CARGO_TARGET_DIR")
    base = pathlib.Path(target) if target else ROOT / "target"
    if not base.is_absolute():
        base = ROOT / base
    return base / "release"


def controller_svc():
    path = release_dir() / "controller-svc"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: build it with `cargo build --release -p controller-svc`")
    return str(path)


def run_rust(name, dim, budget, seeds, cdeoloc_overrides=None, algorithm=None):
    """CDEOLOC and DE/rand/1/bin (or one of them) over seeds 0..seeds, as optimize-bench --json reports them."""
    command = [controller_svc(), "optimize-bench", "--function", name, "--dim", str(dim), "--evals", str(budget),
               "--seeds", str(seeds), "--json"]
    if cdeoloc_overrides is not None:
        command += ["--cdeoloc", json.dumps(cdeoloc_overrides)]
    if algorithm is not None:
        command += ["--algorithm", algorithm]
    output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    return json.loads(output)


def rust_definition(name, dim, points):
    """The Rust definition of one function: its values at `points`, its bounds, rotation and shift."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as handle:
        json.dump([list(map(float, p)) for p in points], handle)
        path = handle.name
    try:
        command = [controller_svc(), "optimize-bench", "--function", name, "--dim", str(dim), "--points", path]
        return json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
    finally:
        os.unlink(path)


def rust_suite():
    """The Rust suite's list of functions with their codes, intervals and flags."""
    command = [controller_svc(), "optimize-bench", "--suite"]
    return json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)


def quantile(values, p):
    """Type 7 (numpy's default, and the Rust report's)."""
    return float(np.quantile(np.asarray(values, dtype=float), p))
