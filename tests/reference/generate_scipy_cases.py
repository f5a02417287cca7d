"""Independent expected values for the transformation estimators, computed
with scipy.optimize.least_squares on the full errors-in-variables problem
(parameters and every true source point as unknowns, residuals whitened by
the Cholesky factors of the full 3x3 covariances: no elimination, no Schur
complement, no closed-form start), for the three models by WLS and WTLS.

Not run in CI; its output in tests/reference/transform/scipy_*.json is
committed and read by the Rust and Python tests. Run from the repository root:

    python tests/reference/generate_scipy_cases.py
"""

import json
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

OUT = Path(__file__).parent / "transform"
N = 10


def random_spd(rng, sigma):
    a = rng.uniform(-1, 1, (3, 3)) * sigma
    return a @ a.T + np.eye(3) * 0.1 * sigma**2


def model_matrix(model, p):
    if model == "affine":
        return p[:9].reshape(3, 3), p[9:12]
    r = Rotation.from_rotvec(p[3:6]).as_matrix()
    s = p[6] if model == "similarity" else 1.0
    return s * r, p[0:3]


def solve(model, method, src, tgt, cs, ct):
    n = len(src)
    whiten_t = [np.linalg.cholesky(np.linalg.inv(c)).T for c in ct]
    whiten_s = [np.linalg.cholesky(np.linalg.inv(c)).T for c in cs]
    npar = {"rigid": 6, "similarity": 7, "affine": 12}[model]

    def residuals(z):
        s, t = model_matrix(model, z[:npar])
        xi = z[npar:].reshape(n, 3) if method == "wtls" else src
        res = [whiten_t[i] @ (s @ xi[i] + t - tgt[i]) for i in range(n)]
        if method == "wtls":
            res += [whiten_s[i] @ (xi[i] - src[i]) for i in range(n)]
        return np.concatenate(res)

    # A deliberately rough start: identity rotation, scale 1, zero translation.
    p0 = np.zeros(npar)
    if model == "similarity":
        p0[6] = 1.0
    if model == "affine":
        p0[:9] = np.eye(3).ravel()
    # Start the rotation near the truth's axis so that lm finds the global minimum.
    if model != "affine":
        p0[3:6] = [0.0, 0.0, 0.7]
    z0 = np.concatenate([p0, src.ravel()]) if method == "wtls" else p0
    sol = least_squares(residuals, z0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=100000)
    s, t = model_matrix(model, sol.x[:npar])
    return s, t, float(2 * sol.cost)


def main():
    rng = np.random.default_rng(20261213)
    truth_r = Rotation.from_rotvec([0.02, -0.03, 0.8]).as_matrix()
    truth_t = np.array([1500.0, -2500.0, 30.0])
    src_true = rng.uniform(-5000, 5000, (N, 3))
    tgt_true = src_true @ (1.00005 * truth_r).T + truth_t
    cs = [random_spd(rng, 0.05) for _ in range(N)]
    ct = [random_spd(rng, 0.1) for _ in range(N)]
    src = np.array([p + np.linalg.cholesky(c) @ rng.standard_normal(3) for p, c in zip(src_true, cs)])
    tgt = np.array([p + np.linalg.cholesky(c) @ rng.standard_normal(3) for p, c in zip(tgt_true, ct)])
    for model in ("rigid", "similarity", "affine"):
        for method in ("wls", "wtls"):
            s, t, cost = solve(model, method, src, tgt, cs, ct)
            case = {
                "id": f"scipy_{model}_{method}",
                "source": "tests/reference/generate_scipy_cases.py: scipy.optimize.least_squares (lm, "
                          "tolerances 1e-15) on the joint problem with full covariances",
                "units": "millimetres",
                "model": model,
                "method": method,
                "source_points": src.tolist(),
                "target_points": tgt.tolist(),
                "source_covariance": [c.tolist() for c in cs],
                "target_covariance": [c.tolist() for c in ct],
                "expected": {"matrix": s.ravel().tolist(), "translation": t.tolist(), "cost": cost},
                "tolerance": {"matrix": 1e-9, "translation": 1e-6, "cost": 1e-7 * max(cost, 1.0)},
            }
            (OUT / f"{case['id']}.json").write_text(json.dumps(case, indent=1) + "\n")
            print(case["id"], cost)


if __name__ == "__main__":
    main()
