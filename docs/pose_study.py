"""[Yang2015]'s error analysis recomputed: the yaw's sensitivity to the
mapping (Fig. 4), to the camera offset (Fig. 5) and to pitch and roll
(Fig. 6) at pitch = roll = 10 deg, beam (5, 5) deg; the combined case
(inclinometer 0.005 deg, mapping 0.01 deg) by first-order propagation
(eqs. 9, 10) and by Monte Carlo; and the roll error over the inclinometer's
range (eq. 9).

    python docs/pose_study.py

writes docs/pose-study.png and the results section of docs/pose-study.md.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from metronet import target

HERE = Path(__file__).parent
D = math.pi / 180
PITCH = ROLL = 10 * D
MU = NU = 5 * D
SWEEP = np.linspace(-0.1, 0.1, 41) * D


def sensitivity():
    base = float(target.yaw(0.0, MU, NU, PITCH, ROLL))
    yaw = lambda **kw: target.yaw(0.0, kw.get("mu", MU), kw.get("nu", NU), kw.get("pitch", PITCH),  # noqa: E731
                                  kw.get("roll", ROLL), kw.get("da", 0.0)) - base
    return {
        "mu": yaw(mu=MU + SWEEP), "nu": yaw(nu=NU + SWEEP), "delta_alpha": yaw(da=SWEEP),
        "pitch": yaw(pitch=PITCH + SWEEP), "roll": yaw(roll=ROLL + SWEEP),
    }


def combined(samples):
    ix, iy = math.asin(math.cos(PITCH) * math.sin(ROLL)), PITCH
    s_incl, s_map = 0.005 * D, 0.01 * D
    s_roll = float(target.roll_std(ix, iy, s_incl))
    s_yaw = float(target.yaw_std(MU, NU, PITCH, ROLL, s_mu=s_map, s_nu=s_map, s_pitch=s_incl, s_roll=s_roll))
    mc = target.monte_carlo(0.0, MU, NU, ix, iy, s_incl=s_incl, s_mu=s_map, s_nu=s_map, samples=samples, seed=7)
    return {"yaw": (s_yaw, mc["yaw"]), "pitch": (s_incl, mc["pitch"]), "roll": (s_roll, mc["roll"])}


def roll_over_range():
    gx = np.linspace(-15, 15, 61) * D
    return gx, {b: target.roll_std(gx, b * D, 0.005 * D) for b in (0, 5, 10, 15)}


def plot(sens, rng, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 4, figsize=(19, 4.5))
    x = SWEEP / D
    for key, label in (("mu", "mu"), ("nu", "nu")):
        ax[0].plot(x, sens[key] / D, label=f"deviation of {label}")
    ax[0].set(title="Fig. 4: mapping deviation", xlabel="deviation, deg", ylabel="yaw error, deg")
    ax[1].plot(x, sens["delta_alpha"] / D)
    ax[1].set(title="Fig. 5: camera offset deviation", xlabel="deviation of delta_alpha, deg", ylabel="yaw error, deg")
    for key in ("pitch", "roll"):
        ax[2].plot(x, sens[key] / D, label=f"deviation of {key}")
    ax[2].set(title="Fig. 6: pitch and roll deviation", xlabel="deviation, deg", ylabel="yaw error, deg")
    gx, rolls = rng
    for b, s in rolls.items():
        ax[3].plot(gx / D, s / D, label=f"pitch {b} deg")
    ax[3].set(title="roll error over the range (eq. 9), s_incl 0.005 deg", xlabel="inclinometer x reading, deg",
              ylabel="roll standard deviation, deg")
    for a in ax:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def table(sens, comb, rng, samples):
    slope = lambda k: (sens[k][-1] - sens[k][0]) / (SWEEP[-1] - SWEEP[0])  # noqa: E731
    lines = ["Results of `python docs/pose_study.py` (pitch = roll = 10 deg, beam (5, 5) deg).", "",
             "| deviation swept over -0.1..+0.1 deg | yaw error per degree | yaw error at +0.1 deg, deg |",
             "|---|---|---|"]
    for k in ("mu", "nu", "delta_alpha", "pitch", "roll"):
        lines.append(f"| {k} | {slope(k):.4f} | {sens[k][-1] / D:+.5f} |")
    lines += ["", f"Combined case (inclinometer 0.005 deg, mapping 0.01 deg), first order (eqs. 9, 10) against "
              f"Monte Carlo ({samples:,} samples):", "",
              "| | first order, deg | Monte Carlo, deg | difference |", "|---|---|---|---|"]
    for k, (lin, mc) in comb.items():
        lines.append(f"| {k} | {lin / D:.6f} | {mc / D:.6f} | {100 * (mc / lin - 1):+.2f} % |")
    gx, rolls = rng
    lines += ["", "Roll standard deviation over the inclinometer's range (eq. 9, s_incl = 0.005 deg):", "",
              "| pitch | at incl_x = 0 | at 10 deg | at 15 deg |", "|---|---|---|---|"]
    i0, i10, i15 = (np.argmin(np.abs(gx - v * D)) for v in (0, 10, 15))
    for b, s in rolls.items():
        lines.append(f"| {b} deg | {s[i0] / D:.5f} | {s[i10] / D:.5f} | {s[i15] / D:.5f} |")
    return "\n".join(lines)


def main():
    samples = 1_000_000
    sens, comb, rng = sensitivity(), combined(samples), roll_over_range()
    text = table(sens, comb, rng, samples)
    print(text)
    plot(sens, rng, HERE / "pose-study.png")
    doc = HERE / "pose-study.md"
    body = doc.read_text() if doc.exists() else "<!-- results -->\n<!-- /results -->\n"
    doc.write_text(re.sub(r"<!-- results -->.*<!-- /results -->", f"<!-- results -->\n{text}\n<!-- /results -->",
                          body, flags=re.S))


if __name__ == "__main__":
    main()
