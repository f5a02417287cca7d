"""Benchmark: importing a Leica GSI-16 file of 100 000 observations (100
set-ups of 1 000 readings: hz, v, slope distance and target height, each
record 5 words) with `metronet import`'s reader, against splitting the same
file into its words (the least any reader does) in the same run; medians of
paired runs. Target: 2 s.

    make bench   (or: python bench/import_bench.py [--repeats N])
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from metronet.io import gsi

OUT = Path(__file__).parent / "out"


def survey(path: Path, setups: int = 100, readings: int = 1000) -> int:
    """A GSI-16 file of `setups` set-ups of `readings` readings each."""
    lines, block = [], 0
    for s in range(setups):
        block += 1
        lines.append("*" + gsi.word(11, f"{block % 10000:04d}", f"S{s}") + gsi.word(84, "..16", 10_000 * s)
                     + gsi.word(85, "..16", 0) + gsi.word(86, "..16", 0) + gsi.word(88, "..16", 15_500))
        for r in range(readings):
            block += 1
            lines.append("*" + gsi.word(11, f"{block % 10000:04d}", f"P{s}-{r}")
                         + gsi.word(21, ".102", 37 * r % 40_000_000) + gsi.word(22, ".102", 9_500_000 + r)
                         + gsi.word(31, "..06", 200_000 + 13 * r) + gsi.word(87, "..16", 13_000))
    path.write_text("\n".join(lines) + "\n")
    return setups * readings


def words(path: Path) -> int:
    return sum(len(line.split()) for line in path.read_text().splitlines())


def main() -> None:
    a = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    a.add_argument("--repeats", type=int, default=5)
    args = a.parse_args()
    OUT.mkdir(exist_ok=True)
    path = OUT / "import_bench.gsi"
    n = survey(path)
    ours, floor = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        doc, _ = gsi.read(path)
        ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        words(path)
        floor.append(time.perf_counter() - t0)
        assert len(doc["observations"]) == n
    ratios = sorted(o / f for o, f in zip(ours, floor))
    print(f"GSI-16 import, {n} observations ({path.stat().st_size / 1e6:.1f} MB): "
          f"{statistics.median(ours):.2f} s (target 2 s; range {min(ours):.2f}-{max(ours):.2f}); "
          f"splitting into words alone {statistics.median(floor):.3f} s; ratio {statistics.median(ratios):.1f} "
          f"({ratios[0]:.1f}-{ratios[-1]:.1f}), {args.repeats} paired runs")


if __name__ == "__main__":
    main()
