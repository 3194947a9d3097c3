"""Golden check: performance work must not change a single bit of the results.

Each case runs a variant of the paper study for 1 s with the master and hashes the CSV the
CsvRecorder writes (repr floats: every bit of every recorded value).  The hashes in
tests/data/bit_identical.json were computed BEFORE the master and the FMUs were optimized
(issue 6), so the comparison is against the unoptimized code, not against itself.  Besides the
three paper variants the cases cover the Jacobi algorithm, RK4 sub-steps in the plant and the
observer, the NTSMC boundary layer and the fully compensated PD law: every hot path that was
touched.

The FMUs' arithmetic goes through libm (sin, cos, pow), whose last bits may differ between C
libraries or CPUs (glibc picks FMA variants at run time).  The JSON stores a fingerprint of this
libm; on a machine with another fingerprint the test skips, saying so, instead of failing.

Regenerating the hashes is legitimate only for a change that is meant to change the numbers
(a model fix, or an optimization whose change of rounding was argued and accepted), and must be
a commit of its own that says why.  Compute them from the commit that makes the intended change
and nothing else, in a clean checkout (other work in progress must not leak into them):

    git worktree add /tmp/golden <commit> && cd /tmp/golden
    python -m fmus.build && python tests/test_bit_identical.py --regenerate
    cp tests/data/bit_identical.json <your checkout>/tests/data/

--regenerate rewrites tests/data/bit_identical.json (cases, hashes, the commit, the libm
fingerprint).  The 2x2 paths of fmus/shared/linalg.py are also checked here, bit for bit,
against the general loops they replace, on random and special (signed zero, tie) inputs.
"""
import copy
import hashlib
import json
import math
import platform
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cosim.description import config
from cosim.results.recorder import CsvRecorder  # noqa: E402
from cosim.run import execution  # noqa: E402
from fmus.shared import linalg  # noqa: E402

GOLDEN = Path(__file__).resolve().parent / "data" / "bit_identical.json"
STOP = 1.0

#: Variants added to paper.json for the cases that the paper's own variants do not exercise.
EXTRA_VARIANTS = {
    "substeps-layer": {"description": "RK4 sub-steps in plant and observer, NTSMC boundary layer",
                       "parameters": {"plant": {"n_substeps": 3}, "observer": {"n_substeps": 2},
                                      "controller": {"u2_phi": 0.01}}},
    "pd-full": {"description": "PD with full model compensation",
                "parameters": {"controller": {"law": 1, "pd_compensation": 2}}},
}

#: case name -> (variant, experiment overrides)
CASES = {
    "NDO-NTSMC": ("NDO-NTSMC", {}),
    "NTSMC": ("NTSMC", {}),
    "NDO-PD": ("NDO-PD", {}),
    "NDO-NTSMC-jacobi": ("NDO-NTSMC", {"algorithm": "jacobi"}),
    "substeps-layer": ("substeps-layer", {}),
    "pd-full": ("pd-full", {}),
}


def libm_fingerprint():
    """SHA-256 of libm results on arguments like the model's (sin, cos, pow): equal -> same last bits."""
    values = []
    for k in range(1, 2000):
        x = k * 0.00137 - 1.3
        values += [math.sin(x), math.cos(x), abs(x) ** (5 / 3), abs(x) ** (1 / 3), abs(x) ** (2 / 3)]
    return hashlib.sha256(json.dumps([v.hex() for v in values]).encode()).hexdigest()


def study_file(folder):
    """paper.json with the extra variants, written to ``folder``."""
    data = json.loads((ROOT / "paper.json").read_text())
    data["variants"] = {**data["variants"], **copy.deepcopy(EXTRA_VARIANTS)}
    path = Path(folder) / "paper_golden.json"
    path.write_text(json.dumps(data, indent=1))
    return path


def run_hashes(folder):
    """case -> SHA-256 of the CSV that a 1 s run writes."""
    study = config.load(study_file(folder))
    hashes = {}
    for case, (variant, overrides) in CASES.items():
        csv_path = Path(folder) / f"{case}.csv"
        result = execution.Run(study.system(variant, {"stop": STOP, **overrides})).execute([CsvRecorder(csv_path)])
        assert result.status == "ok", result.error and result.error.report()
        hashes[case] = hashlib.sha256(csv_path.read_bytes()).hexdigest()
    return hashes


def test_results_are_bit_identical_to_the_unoptimized_code(tmp_path):
    golden = json.loads(GOLDEN.read_text())
    if golden["libm_fingerprint"] != libm_fingerprint():
        pytest.skip(f"this machine's libm rounds differently from the one the hashes were made with "
                    f"({golden['machine']}); regenerate them here from the unoptimized commit "
                    f"{golden['computed_at_commit']} to use this check")
    assert set(golden["cases"]) == set(CASES)
    hashes = run_hashes(tmp_path)
    changed = [case for case in CASES if hashes[case] != golden["cases"][case]]
    assert not changed, f"results changed bits in {changed} (see this file's docstring before regenerating)"


def test_a_paced_run_writes_the_golden_csv(tmp_path):
    """Pacing (cosim.run.pacing) only waits between steps: NDO-PD paced at factor 4 (0.25 s of wall) writes
    the CSV of the golden hash, bit for bit."""
    golden = json.loads(GOLDEN.read_text())
    if golden["libm_fingerprint"] != libm_fingerprint():
        pytest.skip("this machine's libm rounds differently from the one the hashes were made with")
    csv_path = tmp_path / "paced.csv"
    system = config.load(study_file(tmp_path)).system("NDO-PD", {"stop": STOP, "real_time": 4.0})
    result = execution.Run(system).execute([CsvRecorder(csv_path)])
    assert result.status == "ok" and result.pacing["steps"] == 1000
    assert hashlib.sha256(csv_path.read_bytes()).hexdigest() == golden["cases"]["NDO-PD"]


# --- the written-out 2x2 paths of fmus/shared/linalg.py against the loops they replace ---------
def _general_solve(a, b):
    """linalg.solve as it was before the 2x2 path (Gaussian elimination with partial pivoting)."""
    n = len(b)
    m = [list(row) + [bi] for row, bi in zip(a, b)]
    for k in range(n):
        p = max(range(k, n), key=lambda i: abs(m[i][k]))
        if m[p][k] == 0.0:
            raise ZeroDivisionError("singular matrix")
        m[k], m[p] = m[p], m[k]
        for i in range(k + 1, n):
            f = m[i][k] / m[k][k]
            if f != 0.0:
                for j in range(k, n + 1):
                    m[i][j] -= f * m[k][j]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (m[i][n] - sum(m[i][j] * x[j] for j in range(i + 1, n))) / m[i][i]
    return x


def _general_inverse(a):
    cols = [_general_solve(a, e) for e in ([1.0, 0.0], [0.0, 1.0])]
    return [cols[j][i] for i in range(2) for j in range(2)]      # the rows of A^-1, flattened


def _bits(values):
    return [float(v).hex() for v in (values if isinstance(values, list) else [values])]


def _outcome(fn, *args):
    try:
        return _bits(fn(*args))
    except ZeroDivisionError:
        return "singular"


#: doubles with the cases that matter to rounding and pivoting: signed zeros, ties, extremes
DOUBLES = st.one_of(st.floats(allow_nan=False, allow_infinity=False, width=64),
                    st.sampled_from([0.0, -0.0, 1.0, -1.0, 2.0, 0.5, 1e-300, -1e-300, 1e300, 5e-324]))
VECTOR = st.lists(DOUBLES, min_size=2, max_size=2)
MATRIX = st.lists(VECTOR, min_size=2, max_size=2)


@settings(max_examples=400, deadline=None)
@given(MATRIX, VECTOR)
def test_2x2_solve_is_the_general_elimination_to_the_bit(a, b):
    assert _outcome(linalg.solve, a, b) == _outcome(_general_solve, a, b)
    assert _outcome(lambda m: [v for row in linalg.inverse(m) for v in row], a) == _outcome(_general_inverse, a)


@settings(max_examples=400, deadline=None)
@given(MATRIX, VECTOR, VECTOR)
def test_2x2_products_are_the_general_sums_to_the_bit(a, x, y):
    assert _bits(linalg.matvec(a, x)) == _bits([sum(aij * xj for aij, xj in zip(row, x)) for row in a])
    assert _bits(linalg.vecmat(x, a)) == _bits([sum(x[i] * a[i][j] for i in range(2)) for j in range(2)])
    assert _bits(linalg.dot(x, y)) == _bits(sum(xi * yi for xi, yi in zip(x, y)))
    assert _bits(linalg.norm(x)) == _bits(math.sqrt(sum(xi * xi for xi in x)))
    assert _bits(linalg.frobenius(a)) == _bits(math.sqrt(sum(aij * aij for row in a for aij in row)))


def regenerate():
    import subprocess
    import tempfile

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as folder:
        hashes = run_hashes(folder)
    data = {"note": "SHA-256 of the 1 s CSVs of tests/test_bit_identical.py; see its docstring",
            "computed_at_commit": commit, "machine": f"{platform.machine()} {platform.libc_ver()} "
                                                     f"Python {platform.python_version()}",
            "libm_fingerprint": libm_fingerprint(), "stop": STOP, "cases": hashes}
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {GOLDEN}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--regenerate"]:
        sys.exit("usage: python tests/test_bit_identical.py --regenerate   (read the docstring first)")
    regenerate()
