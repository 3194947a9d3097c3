"""The arms' numbers behind the README's "What changes with n": ``python -m studies.report --only arm-properties``.

For the paper's arm (examples/arms/paper2.json with paper.json's observer) and the two n-joint studies
(examples/planar3.json, examples/puma560.json): the extreme eigenvalues of M(q) over random joint angles
(fmus/shared/chain.py, the FMUs' code), the observer's slowest and fastest modes r/lambda(M) and the 98 %
time of the slowest, the largest Coulomb friction, and |q0| of the study's initial pose.  No run: about 1 s.
"""
import json
import math
from pathlib import Path

import numpy as np

from fmus import arms
from fmus.shared import chain

ROOT = Path(__file__).resolve().parent.parent
#: study -> (its system description, its arm)
ARMS = {"paper": ("paper.json", "examples/arms/paper2.json"),
        "planar3": ("examples/planar3.json", "examples/arms/planar3.json"),
        "puma560": ("examples/puma560.json", "examples/arms/puma560.json")}
SAMPLES = 2000          # random joint angles per arm, uniform in [-pi, pi)
SETTLED = 0.02          # the 98 % time: exp(-t r/lambda_max) = 2 %
#: RK4 is stable for h lambda on the negative real axis down to -2.785 (the root of |1 + z + ... + z^4/24| = 1)
RK4_REAL_LIMIT = 2.7852935634052933


def measure(samples=SAMPLES, seed=0):
    rng = np.random.default_rng(seed)
    found = {}
    for name, (study, arm) in ARMS.items():
        description = arms.load(ROOT / arm)
        model = chain.Chain(description)
        parameters = json.loads((ROOT / study).read_text(encoding="utf-8"))["components"]
        r = parameters["observer"]["parameters"]["r"]
        eig = [np.linalg.eigvalsh(np.array(model.inertia(list(rng.uniform(-math.pi, math.pi, model.n)))))
               for _ in range(samples)]
        low, high = float(min(e[0] for e in eig)), float(max(e[-1] for e in eig))
        joints = description["joints"]
        found[name] = {"n": model.n, "samples": samples, "r": r, "lambda_min": low, "lambda_max": high,
                       "slowest": r / high, "fastest": r / low, "settle_98": -math.log(SETTLED) * high / r,
                       "motor_inertia": [j["motor_inertia"] for j in joints],
                       "coulomb": [j["coulomb"] for j in joints],
                       "q0_norm": float(np.linalg.norm(parameters["plant"]["parameters"]["q0"]))}
    return found


def g(x, digits=2):
    """x to ``digits`` significant digits, without an exponent: 1866 -> 1900, 0.134 -> 0.13."""
    return f"{float(f'{x:.{digits}g}'):g}"


def render(data):
    """The README's three bullets on what the n-joint arms change."""
    paper, planar, puma = data["paper"], data["planar3"], data["puma560"]
    rotor = g(min(paper["motor_inertia"]))
    return "\n".join([
        "* *u2's cap.* The printed u2 has a magnitude of at least Gamma and switches at every step, so the",
        "  velocity chatters by about Gamma h / lambda_min(M). Near the singular set of (26), u2 grows to the",
        "  cap Gamma/(2 u2_eps) of R4, and that set is reached more often with more joints. The paper's arm",
        f"  hides both: its {rotor} kg.m2 rotor inertias give lambda_min(M) >= {math.floor(paper['lambda_min'] * 100) / 100:.2f}. The 3-link arm "
        f"has {g(planar['lambda_min'])} and the",
        f"  PUMA {g(puma['lambda_min'])} (the least eigenvalue of M(q) over {puma['samples']} random poses).",
        "  With the default u2_eps = 1e-3 the NTSMC diverges on the 3-link arm, so both studies set",
        "  u2_eps = 0.1 (cap 5 Gamma).",
        "* *Gamma* must exceed the observer error (the unobserved friction, for NTSMC). The PUMA's joint 1",
        f"  alone has {g(puma['coulomb'][0])} N.m of Coulomb friction. Gamma's chi1 |q| depends on where q = 0 is: "
        "at the PUMA's",
        f"  nominal pose |q| is about {g(puma['q0_norm'])} rad.",
        "* *The observer's modes* are r/lambda(M), between r/lambda_max and r/lambda_min. The slowest,",
        f"  r/lambda_max(M), sets the response: {g(puma['slowest'])} 1/s for the PUMA (lambda_max(M) = "
        f"{g(puma['lambda_max'])} kg.m2), a 98 % time of",
        f"  {g(puma['settle_98'], 1)} s (the paper's arm: {g(paper['slowest'])} 1/s, {g(paper['settle_98'])} s). "
        f"The fastest, r/lambda_min(M), {g(planar['fastest'])} 1/s on the 3-link arm and {g(puma['fastest'])} 1/s "
        "on the PUMA,",
        f"  must keep the observer's RK4 stable: h_s r/lambda_min < {RK4_REAL_LIMIT:.3f} (`n_substeps` shortens h_s).",
    ])
