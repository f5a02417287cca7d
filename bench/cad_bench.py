"""Benchmark: exporting 10 000 adjusted points with their station frames to
STEP (target 10 s, importing cadquery included), against building the same
assembly with cadquery and writing it with its own Assembly.export in the
same run (Open CASCADE's default writer, 13 significant digits); the light
STEP (target 1 s; the median of 5 runs), with every point's ellipsoid
(target 5 s; median of 3), each also as a ratio to the full file and to
cadquery's export in the same run; the light file imported by FreeCAD (as
tests/test_freecad.py imports, in its GUI on a virtual display; where
freecad and xvfb-run are installed: "a file FreeCAD imports in seconds");
and to DXF. The 10 000 markers are a simulated 30 km rocket-sled survey,
adjusted first (not timed).

    make bench   (or: python bench/cad_bench.py)
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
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


#: A FreeCAD macro: import the STEP file PATH as tests/test_freecad.py does, write the seconds and objects to OUT.
FREECAD_IMPORT = """
import json, os, time
import FreeCAD
options = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/Import")
options.SetBool("UseLegacyImporter", True)
options.SetBool("ReduceObjects", False)
options.SetBool("ExpandCompound", True)
FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/Import/hSTEP").SetBool("ReadShapeCompoundMode", False)
import ImportGui
try:
    doc = FreeCAD.newDocument("bench")
    t0 = time.time()
    ImportGui.insert(PATH, doc.Name)
    json.dump({"seconds": time.time() - t0, "objects": len(doc.Objects)}, open(OUT, "w"))
finally:
    os._exit(0)
"""


def freecad_import(path: Path):
    """(seconds, objects) FreeCAD took to import `path`, or None where
    FreeCAD or Xvfb is not installed."""
    if not (shutil.which("freecad") and shutil.which("xvfb-run")):
        return None
    out, macro = path.with_suffix(".freecad.json"), path.with_suffix(".FCMacro")
    macro.write_text(f"PATH = {str(path)!r}\nOUT = {str(out)!r}\n{FREECAD_IMPORT}")
    env = dict(os.environ, QTWEBENGINE_CHROMIUM_FLAGS="--no-sandbox")
    subprocess.run(["xvfb-run", "-a", "freecad", str(macro)], env=env, capture_output=True, timeout=1800,
                   cwd=path.parent)
    found = json.loads(out.read_text())
    return found["seconds"], found["objects"]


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

        t_step = timed(export, ".step", cad.Options(light=False))
        t_smr = timed(export, "-smr.step", cad.Options(sphere_mm=38.1, light=False))
        t_light = statistics.median(timed(export, "-light.step", cad.Options(light=True)) for _ in range(5))
        t_light_ell = statistics.median(timed(export, "-light-ell.step", cad.Options(light=True, ellipsoid_scale=100.0))
                                        for _ in range(3))
        t_light_smr = timed(export, "-light-smr.step", cad.Options(light=True, sphere_mm=38.1))
        freecad = freecad_import(folder / "sled-light.step")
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
    print(f"  light STEP (a part per group of named vertices): {t_light:.2f} s (target 1 s); "
          f"{t_light / t_step:.3f} of the full file, {t_light / t_base:.3f} of cadquery's export")
    print(f"  light STEP with every point's ellipsoid (one part of named solids): {t_light_ell:.2f} s (target 5 s); "
          f"{t_light_ell / t_step:.3f} of the full file, {t_light_ell / t_base:.3f} of cadquery's export")
    print(f"  light STEP with a 38.1 mm sphere at every point (one part of named solids): {t_light_smr:.2f} s")
    if freecad:
        print(f"  the light STEP imported by FreeCAD: {freecad[0]:.1f} s, {freecad[1]} objects")
    print(f"  DXF: {t_dxf:.2f} s, {sizes['dxf']:.1f} MB")
    out = Path(__file__).parent / "out"
    out.mkdir(exist_ok=True)
    (out / "cad.json").write_text(json.dumps({"points": points, "frames": stations + 1, "step_s": t_step,
                                              "import_s": t_import, "cadquery_export_s": t_base,
                                              "step_spheres_s": t_smr, "step_light_s": t_light,
                                              "step_light_ellipsoids_s": t_light_ell,
                                              "step_light_spheres_s": t_light_smr,
                                              "freecad_light_import_s": freecad[0] if freecad else None,
                                              "dxf_s": t_dxf}, indent=1))


if __name__ == "__main__":
    main()
