"""Independent expected values for a small noisy network: the synthetic
3-station laser-tracker network (synthetic_network_cases.json) with
deterministic noise on every reading, solved by scipy.optimize.least_squares
on all unknowns at once (12 points, the poses of T2 and T3 as position and
rotation vector, T1's pose held at the truth as the datum), residuals
whitened by the instrument model. Writes datum-invariant quantities: the
weighted sum of squares, dof, distances between point pairs and their
standard deviations (from the inverse of J^T J at the solution).

Not run in CI; its output tests/reference/network/scipy_tracker_noisy.json is
committed and read by the tests. Run from the repository root:

    python tests/reference/generate_network_cases.py
"""

import json
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

HERE = Path(__file__).parent
# Half the AT500 MPEs (the case's suggested noise model), mm and rad.
SIGMA_DIST = (0.005, 0.15e-6)
SIGMA_ANGLE = 3e-6


def main():
    case = next(c for c in json.loads((HERE / "network" / "synthetic_network_cases.json").read_text())["cases"]
                if c["id"] == "synthetic_tracker_network_exact")
    names = sorted(case["truth"]["points"])
    stations = sorted(case["truth"]["stations"])
    truth = np.array([case["truth"]["points"][n] for n in names]) * 1000.0
    poses = {s: (np.array(case["truth"]["stations"][s]["pos"]) * 1000.0,
                 Rotation.from_rotvec(np.radians(case["truth"]["stations"][s]["rotvec_deg"])))
             for s in stations}
    rng = np.random.default_rng(20261213)
    obs = []
    for o in case["observations"]:
        d = o["dist_m"] * 1000.0
        noisy = d + (SIGMA_DIST[0] + SIGMA_DIST[1] * d) * rng.standard_normal()
        # DATAMODEL: sigma_sd = a + b 1e-6 sd, with sd the reading itself.
        obs.append({"station": o["station"], "point": o["point"],
                    "hz": o["az_rad"] + SIGMA_ANGLE * rng.standard_normal(),
                    "v": o["zen_rad"] + SIGMA_ANGLE * rng.standard_normal(),
                    "sd": noisy, "s_sd": SIGMA_DIST[0] + SIGMA_DIST[1] * noisy})

    free_stations = stations[1:]

    def unpack(z):
        pts = z[:36].reshape(12, 3)
        ps = {stations[0]: poses[stations[0]]}
        for k, s in enumerate(free_stations):
            q = z[36 + 6 * k: 42 + 6 * k]
            ps[s] = (q[:3], Rotation.from_rotvec(q[3:]))
        return pts, ps

    def residuals(z):
        pts, ps = unpack(z)
        out = []
        for o in obs:
            t, r = ps[o["station"]]
            x = r.inv().apply(pts[names.index(o["point"])] - t)
            hz = np.arctan2(x[1], x[0])
            dh = (o["hz"] - hz + np.pi) % (2 * np.pi) - np.pi
            v = np.arctan2(np.hypot(x[0], x[1]), x[2])
            out += [dh / SIGMA_ANGLE, (o["v"] - v) / SIGMA_ANGLE, (o["sd"] - np.linalg.norm(x)) / o["s_sd"]]
        return np.array(out)

    # Start from the truth moved by a millimetre or so: the solver does the rest.
    z0 = np.concatenate([truth.ravel() + rng.normal(0, 1.0, 36)] +
                        [np.concatenate([poses[s][0] + rng.normal(0, 1.0, 3), poses[s][1].as_rotvec() + 1e-4])
                         for s in free_stations])
    sol = least_squares(residuals, z0, method="lm", jac="3-point", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=20000)
    # Polish: lm stops on its relative tolerances; restart from its answer
    # with the Jacobian's scaling until the cost no longer moves.
    for _ in range(5):
        sol = least_squares(residuals, sol.x, method="lm", jac="3-point", x_scale="jac", xtol=1e-15, ftol=1e-15,
                            gtol=1e-15, max_nfev=20000)
    print("status", sol.status, "gradient", np.abs(sol.jac.T @ sol.fun).max())
    omega = float(sol.fun @ sol.fun)
    dof = len(sol.fun) - len(z0)
    cov = np.linalg.inv(sol.jac.T @ sol.jac) * omega / dof
    pts, _ = unpack(sol.x)
    pairs = [(0, 7), (3, 11), (1, 9), (4, 5), (2, 10)]
    distances = []
    for a, b in pairs:
        d = pts[b] - pts[a]
        g = np.zeros(len(z0))
        g[3 * a:3 * a + 3] = -d / np.linalg.norm(d)
        g[3 * b:3 * b + 3] = d / np.linalg.norm(d)
        distances.append({"a": names[a], "b": names[b], "distance_mm": float(np.linalg.norm(d)),
                          "sigma_mm": float(np.sqrt(g @ cov @ g))})
    out = {
        "id": "scipy_tracker_noisy",
        "source": "tests/reference/generate_network_cases.py: scipy.optimize.least_squares (lm, tolerances 1e-15) "
                  "on all unknowns, T1's pose held; standard deviations a posteriori (sigma0^2 (J^T J)^-1)",
        "units": "millimetres, radians; hz counter-clockwise",
        "instrument_sigma": {"distance_a_mm": SIGMA_DIST[0], "distance_b_ppm": SIGMA_DIST[1] * 1e6,
                             "angle_rad": SIGMA_ANGLE},
        "observations": [{k: o[k] for k in ("station", "point", "hz", "v", "sd")} for o in obs],
        "points": names, "stations": stations,
        "expected": {"omega": omega, "dof": dof, "sigma0": float(np.sqrt(omega / dof)), "distances": distances},
        # scipy's covariance comes from its 3-point finite-difference Jacobian:
        # good to about 1e-6 relative.
        "tolerance": {"omega_relative": 1e-8, "distance_mm": 1e-7, "sigma_relative": 1e-5},
    }
    (HERE / "network" / "scipy_tracker_noisy.json").write_text(json.dumps(out, indent=1) + "\n")
    print(f"omega {omega:.6f} dof {dof} sigma0 {np.sqrt(omega / dof):.4f}")


if __name__ == "__main__":
    main()
