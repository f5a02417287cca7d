"""Benchmark: exporting 10 000 adjusted points with their station frames to
STEP (target 10 s, importing cadquery included), against building the same
assembly with cadquery and writing it with its own Assembly.export in the
same run (Open CASCADE's default writer, 13 significant digits); the light
STEP (target 1 s), with every point's ellipsoid (target 5 s); and to DXF.
The 10 000 markers are a simulated 30 km rocket-sled survey, adjusted
first (not timed).

    make bench   (or: python bench/cad_bench.py)
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import metronet
from metronet import cad, simulate
from metronet.cad import scene
from metronet.io import jsonfile


def timed(fn, *args, **kw) -> float:
    t0 = time.perf_counter()
    fn(*args, **kw)
    return time.perf_counter() - t0


def main() -> None:
    t0 = time.perf_counter()
    import cadquery as cq

    t_import = time.perf_counter() - t0
    from metronet.cad import step

    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        doc = simulate.rocket_sled_tables(markers=10_000, seed=2)
        (folder / "sled.json").write_text(jsonfile.dumps(doc))
        res = metronet.load_network(folder / "sled.json").adjust().to_dict()
        (folder / "sled-results.json").write_text(jsonfile.dumps(res))
        points, stations = len(res["points"]), len(res["stations"])

        def export(suffix, options=None):
            out = folder / f"sled{suffix}"
            cad.writer(out, scene.read(folder / "sled-results.json"), "sled", options)(out)
            return out

        t_step = timed(export, ".step")
        t_smr = timed(export, "-smr.step", cad.Options(sphere_mm=38.1))
        t_light = timed(export, "-light.step", cad.Options(light=True))
        t_light_ell = timed(export, "-light-ell.step", cad.Options(light=True, ellipsoid_scale=100.0))
        t_dxf = timed(export, ".dxf")

        def baseline():
            """The same assembly built with cadquery and written by its Assembly.export."""
            sc = scene.from_results(json.loads((folder / "sled-results.json").read_text()), "sled")
            root = cq.Assembly(name="sled")
            groups = {}
            for f in sc.frames:
                frame = cq.Assembly(name=f.name, loc=step._location(cq, f.origin, f.rotation))
                for k, axis in enumerate("XYZ"):
                    frame.add(step._arrow(cq, k, 100.0), name=f"{f.name}_{axis}")
                groups.setdefault(f.group, cq.Assembly(name=f.group)).add(frame)
            for p in sc.points:
                groups.setdefault(p.group, cq.Assembly(name=p.group)).add(
                    cq.Compound.makeCompound([cq.Vertex.makeVertex(*p.xyz)]), name=p.id)
            for g in groups.values():
                root.add(g)
            root.export(str(folder / "baseline.step"))

        t_base = timed(baseline)
        sizes = {k: (folder / n).stat().st_size / 1e6 for k, n in
                 (("step", "sled.step"), ("baseline", "baseline.step"), ("dxf", "sled.dxf"))}

    print(f"CAD export: {points} points, {stations} station frames (rocket sled, 30 km)")
    print(f"  STEP (read the results file, build, write 17 digits): {t_step:.2f} s, {sizes['step']:.1f} MB; "
          f"with importing cadquery ({t_import:.2f} s) {t_step + t_import:.2f} s (target 10 s)")
    print(f"  the same through cadquery's Assembly.export (13 digits, unnamed points and groups): {t_base:.2f} s, "
          f"{sizes['baseline']:.1f} MB; ratio metronet / cadquery {t_step / t_base:.2f}")
    print(f"  STEP with a 38.1 mm sphere at every point: {t_smr:.2f} s")
    print(f"  light STEP (a part per group of named vertices): {t_light:.2f} s (target 1 s)")
    print(f"  light STEP with every point's ellipsoid (one part of named solids): {t_light_ell:.2f} s (target 5 s)")
    print(f"  DXF: {t_dxf:.2f} s, {sizes['dxf']:.1f} MB")
    out = Path(__file__).parent / "out"
    out.mkdir(exist_ok=True)
    (out / "cad.json").write_text(json.dumps({"points": points, "frames": stations + 1, "step_s": t_step,
                                              "import_s": t_import, "cadquery_export_s": t_base,
                                              "step_spheres_s": t_smr, "step_light_s": t_light,
                                              "step_light_ellipsoids_s": t_light_ell,
                                              "dxf_s": t_dxf}, indent=1))


if __name__ == "__main__":
    main()
