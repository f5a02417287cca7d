"""Build the declarative reference cases in tests/reference/ from the shared
reference datasets (../shared/reference/datasets) and the papers' tables.

Not run in CI; the cases it writes are committed. Every case carries its
`source`, tolerances per quantity with their unit, and, for expected failures,
the error kind. Run from the repository root:

    python tests/reference/make_cases.py ../shared/reference
"""

import csv
import json
import sys
from pathlib import Path

HERE = Path(__file__).parent


def write(path: Path, case: dict) -> None:
    path.write_text(json.dumps(case, indent=1) + "\n")


def ghilani(datasets: Path) -> None:
    rows = list(csv.DictReader(open(datasets / "sim3d_ghilani_4pt.csv")))
    sol = json.load(open(datasets / "sim3d_ghilani_4pt_solution.json"))["ghilani_3d_conformal_4pt"]
    common = {
        "units": "metres; standard deviations in the same unit as the coordinates",
        "source_points": [[float(r[k]) for k in "xyz"] for r in rows],
        "target_points": [[float(r[k]) for k in "XYZ"] for r in rows],
        "source_sigma": [[float(r["s" + k]) for k in "xyz"] for r in rows],
        "target_sigma": [[float(r["s" + k]) for k in "XYZ"] for r in rows],
        "model": "similarity",
    }
    w = sol["computed_this_work"]["wtls_given_sigmas"]
    write(HERE / "transform/ghilani_4pt_wtls.json", {
        **common,
        "id": "ghilani_4pt_wtls",
        "source": "Ghilani & Wolf, Adjustment Computations, 3D conformal example; "
                  "shared/reference/datasets/sim3d_ghilani_4pt_solution.json (computed, agrees with a public "
                  "MATLAB implementation to 10 digits)",
        "method": "wtls",
        "expected": {"scale": w["scale"], "rotation": sum(w["R"], []), "translation": w["t"],
                     "cost": w["Omega"], "sigma0": w["sigma0"],
                     "sd_scale": w["sd_scale"], "sd_translation": w["sd_t_m"]},
        "tolerance": {"scale": 1e-9, "rotation": 1e-9, "translation": 1e-5, "cost": 1e-6, "sigma0": 1e-6,
                      "sd_scale": 1e-10, "sd_translation": 1e-6},
    })
    ls = sol["computed_this_work"]["ls_unweighted_errors_in_X_only"]
    write(HERE / "transform/ghilani_4pt_ls.json", {
        **common,
        "id": "ghilani_4pt_ls",
        "source": "as ghilani_4pt_wtls; unweighted least squares with errors in X only",
        "method": "ls",
        "expected": {"scale": ls["scale"], "rotation": sum(ls["R"], []), "translation": ls["t"],
                     "sigma0": ls["sigma0_ls"], "sd_scale": ls["sd_scale_ppm"] * 1e-6,
                     "sd_translation": ls["sd_t_m"]},
        "tolerance": {"scale": 1e-9, "rotation": 1e-9, "translation": 1e-5, "sigma0": 1e-8,
                      "sd_scale": 1e-10, "sd_translation": 1e-6},
    })


# [LiZhaoLin2015] Table 1 (mm): true coordinates, station A -> station B.
TABLE1 = [
    ([-835.6096, -4201.3058, 1448.4090], [4040.4046, -6225.0700, 1410.3734]),
    ([7.8882, -4188.4910, 3184.8787], [4639.0776, -5635.7018, 3148.5373]),
    ([334.8346, -4123.6698, -405.8641], [4822.2308, -5344.9586, -441.2323]),
    ([-3695.4548, 2071.2475, -2410.7936], [-2389.4283, -3704.7651, -2426.6054]),
    ([-1793.1513, -877.5948, -1839.0218], [1031.1693, -4495.0362, -1864.1698]),
    ([-2697.0803, -4147.5990, -4234.6223], [2658.9527, -7458.5234, -4276.0114]),
]
R_TABLE = [0.716882, -0.697192, 0.001681, 0.697191, 0.716871, -0.004548, 0.001966, 0.004432, 0.999988]
T0 = [-1707.886513, 2624.108865, 17.755234]


def lizhaolin() -> None:
    for method in ("ls", "wtls"):
        write(HERE / f"transform/lizhaolin2015_table1_affine_{method}.json", {
            "id": f"lizhaolin2015_table1_affine_{method}",
            "source": "[LiZhaoLin2015] Table 1 (true coordinates, no noise) and the simulation's R, T0; "
                      "the data satisfy P' = R P - T0 (PAPERS.md part C note), so T = -T0. R and T0 are "
                      "printed to 6 decimals and the coordinates to 4: tolerances follow the rounding.",
            "units": "millimetres",
            "model": "affine",
            "method": method,
            "source_points": [p for p, _ in TABLE1],
            "target_points": [q for _, q in TABLE1],
            "expected": {"matrix": R_TABLE, "translation": [-t for t in T0]},
            "tolerance": {"matrix": 2e-6, "translation": 2e-2},
        })


def failures() -> None:
    line = [[100.0 * i, 200.0 * i, 300.0 * i] for i in range(5)]
    write(HERE / "transform/fail_collinear_similarity.json", {
        "id": "fail_collinear_similarity",
        "source": "constructed: five points on one line leave the rotation about it free",
        "model": "similarity", "method": "ls",
        "source_points": line, "target_points": line,
        "expect_error": "DatumDefect", "expect_message": "rotation about the line",
    })
    plane = [[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [0.0, 1000.0, 0.0], [1000.0, 1000.0, 0.0], [500.0, 300.0, 0.0]]
    write(HERE / "transform/fail_coplanar_affine.json", {
        "id": "fail_coplanar_affine",
        "source": "constructed: coplanar points leave an affine map free along the plane normal",
        "model": "affine", "method": "wtls",
        "source_points": plane, "target_points": plane,
        "expect_error": "DatumDefect", "expect_message": "plane normal",
    })
    write(HERE / "transform/fail_too_few_rigid.json", {
        "id": "fail_too_few_rigid",
        "source": "constructed: two points cannot fix a rigid motion",
        "model": "rigid", "method": "ls",
        "source_points": line[:2], "target_points": line[:2],
        "expect_error": "TooFewPoints", "expect_message": "at least 3 points",
    })


def network(reference: Path) -> None:
    src = reference / "datasets" / "synthetic_network_cases.json"
    (HERE / "network" / "synthetic_network_cases.json").write_text(json.dumps(json.load(open(src)), indent=1) + "\n")


def helmert(reference: Path) -> None:
    for name in ("iogp_gn7-2_helmert_examples.json", "proj_helmert_gie_cases.json"):
        data = json.load(open(reference / "datasets" / name))
        (HERE / "helmert" / name).write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    reference = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/reference")
    ghilani(reference / "datasets")
    lizhaolin()
    failures()
    helmert(reference)
    network(reference)
