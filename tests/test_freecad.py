"""The STEP files as a CAD user gets them: imported by FreeCAD 0.20
(Debian's freecad package, which .ci/run installs with Xvfb), every
object's label, group, placement and vertices against the results file.
FreeCAD runs as a user runs it, in its GUI (on a virtual display,
`xvfb-run`), with the legacy importer and STEP compound merge off:
headless (`freecadcmd`) its importer crashes on a file of more than one
shape on some machines (SIGSEGV in Import::Module::importer, a box
alone imports). Under CI (CI=true) a missing FreeCAD fails the test
instead of skipping it."""

import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from metronet import cli, simulate
from metronet.io import templates
from metronet.io.files import save_document

FREECAD, XVFB = shutil.which("freecad"), shutil.which("xvfb-run")
pytestmark = pytest.mark.skipif((FREECAD is None or XVFB is None) and not os.environ.get("CI"),
                                reason="FreeCAD (freecad) and Xvfb (xvfb-run) are not installed (CI installs them)")
if not os.environ.get("CI"):
    pytest.importorskip("cadquery", reason="the cad extra is not installed")

#: The objects a shape becomes: a part's first instance a feature, each
#: further one a link to it (a sphere at every point: one sphere part).
FEATURES = ("Part::Feature", "App::Link")
GROUPS = {"marker": "markers", "temporary": "temporary", "scalebar": "scale_bars", "control": "control"}

#: A FreeCAD macro: import each STEP file into its own document and dump
#: every object (label, type, placement as a 4x4 matrix, vertices, parents);
#: then leave FreeCAD, whatever happened.
SCRIPT = """
import json, os, traceback
import FreeCAD
options = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/Import")
options.SetBool("UseLegacyImporter", True)
options.SetBool("ReduceObjects", False)  # an object per instance
options.SetBool("ExpandCompound", True)
FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/Import/hSTEP").SetBool("ReadShapeCompoundMode", False)
import ImportGui
import Part
try:
    out = {}
    for k, path in enumerate(PATHS):
        doc = FreeCAD.newDocument("d%d" % k)
        ImportGui.insert(path, doc.Name)
        objects = []
        for o in doc.Objects:
            # (its groups: a part's first instance is also in the InList of its links)
            groups = ("App::LinkGroup", "App::Part", "Part::Compound2")
            d = {"label": o.Label, "type": o.TypeId, "parents": [p.Label for p in o.InList if p.TypeId in groups]}
            if hasattr(o, "Placement"):
                d["placement"] = list(o.Placement.toMatrix().A)
            if o.TypeId in FEATURES:
                d["vertices"] = [[v.X, v.Y, v.Z] for v in Part.getShape(o).Vertexes]
                d["solids"] = len(Part.getShape(o).Solids)
            objects.append(d)
        out[path] = objects
    json.dump(out, open(OUT, "w", encoding="utf-8"), ensure_ascii=False)
except Exception:
    open(OUT + ".error", "w", encoding="utf-8").write(traceback.format_exc())
finally:
    os._exit(0)
"""


def freecad_objects(tmp_path, paths):
    """What FreeCAD makes of each STEP file: {path: [object, ...]}."""
    assert FREECAD and XVFB, "FreeCAD (freecad) or Xvfb (xvfb-run) is not installed"
    out = tmp_path / "objects.json"
    macro = tmp_path / "dump.FCMacro"
    macro.write_text(f"PATHS = {[str(p) for p in paths]!r}\nOUT = {str(out)!r}\nFEATURES = {FEATURES!r}\n{SCRIPT}",
                     encoding="utf-8")
    # FreeCAD's own Python, not the test's venv; its web view without a
    # sandbox (which refuses root).
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    env.update(QTWEBENGINE_CHROMIUM_FLAGS="--no-sandbox", HOME=str(tmp_path))
    done = subprocess.run([XVFB, "-a", FREECAD, str(macro)], capture_output=True, text=True, timeout=900,
                          env=env, cwd=tmp_path)
    error = tmp_path / "objects.json.error"
    assert out.exists(), (error.read_text() if error.exists() else "") + done.stdout[-2000:] + done.stderr[-2000:]
    return {p: json.loads(out.read_text(encoding="utf-8"))[str(p)] for p in paths}


def matrix(o):
    return np.array(o["placement"]).reshape(4, 4)


def features(objects, group):
    return [o for o in objects if o["type"] in FEATURES and o["parents"] == [group]]


def frames(objects, group):
    """{label: placement} of a group's frames: each a group of its own
    holding its triad, the arrows `<frame>_X`, `_Y`, `_Z` along its axes
    (100 mm, from its origin), and nothing else."""
    out = {}
    for o in objects:
        arrows = {a["label"]: a for a in features(objects, o["label"])}
        if o["parents"] == [group] and o["type"] not in FEATURES and f"{o['label']}_X" in arrows:
            assert sorted(arrows) == [f"{o['label']}_{axis}" for axis in "XYZ"], o["label"]
            for k, axis in enumerate("XYZ"):
                a = arrows[f"{o['label']}_{axis}"]
                assert np.allclose(matrix(a), np.eye(4), atol=0) and [0, 0, 0] in a["vertices"]
                assert list(100 * np.eye(3)[k]) in a["vertices"]
            out[o["label"]] = matrix(o)
    return out


def test_freecad_imports_every_kind_of_step_file(tmp_path):
    # A network with names a CAD user has (umlaut, diameter sign, hash), spheres and ellipsoids.
    doc = simulate.rocket_sled_tables(markers=60, seed=3)
    renamed = {"M0003": "Punkt-ä", "M0004": "Bohrung Ø12 #1"}
    for table in ("points", "observations", "scale_bars"):
        rows = doc[table].rows() if hasattr(doc[table], "rows") else doc[table]
        for r in rows:
            for k in ("id", "point", "point_a", "point_b"):
                if r.get(k) in renamed:
                    r[k] = renamed[r[k]]
        doc[table] = rows
    save_document(tmp_path / "sled.json", doc)
    net = tmp_path / "sled.step"
    assert cli.main(["adjust", str(tmp_path / "sled.json"), "-o", str(tmp_path / "sled-results.json"),
                     "--step", str(net), "--sphere", "38.1", "--ellipsoids", "100"]) == 0
    templates.write("transform", tmp_path / "t.xlsx")
    fit_step = tmp_path / "t.step"
    assert cli.main(["transform", str(tmp_path / "t.xlsx"), "-o", str(tmp_path / "t.json"),
                     "--step", str(fit_step)]) == 0
    save_document(tmp_path / "p.json", simulate.laser_target(poses=6, seed=2))
    pose_step = tmp_path / "p.step"
    assert cli.main(["pose", str(tmp_path / "p.json"), "-o", str(tmp_path / "p-res.json"),
                     "--step", str(pose_step)]) == 0
    light = tmp_path / "light.step"
    assert cli.main(["export", "step", str(tmp_path / "sled-results.json"), "-o", str(light), "--light",
                     "--ellipsoids", "100", "--sphere", "38.1"]) == 0
    got = freecad_objects(tmp_path, [net, fit_step, pose_step, light])

    res = json.loads((tmp_path / "sled-results.json").read_text(encoding="utf-8"))
    objects = got[net]
    worst = 0.0
    for role, group in GROUPS.items():
        expected = {p["id"]: p for p in res["points"] if p["role"] == role}
        found = features(objects, group)
        # Every label is its point's id, exactly, once: FreeCAD renamed none.
        assert sorted(o["label"] for o in found) == sorted(expected)
        for o in found:
            p = expected[o["label"]]
            assert len(o["vertices"]) == 1
            worst = max(worst, float(np.abs(np.subtract(o["vertices"][0], [p["x_mm"], p["y_mm"], p["z_mm"]])).max()))
    assert worst <= 1e-9, worst
    assert {"Punkt-ä", "Bohrung Ø12 #1"} <= {o["label"] for o in objects}
    placed = frames(objects, "stations")
    assert sorted(placed) == sorted(s["id"] for s in res["stations"])
    for s in res["stations"]:
        m = placed[s["id"]]
        np.testing.assert_allclose(m[:3, 3], [s["x_mm"], s["y_mm"], s["z_mm"]], atol=1e-9)
        np.testing.assert_allclose(m[:3, :3], np.reshape(s["rotation"], (3, 3)), atol=1e-12)
    # A sphere at every point; an ellipsoid named <id>_ell95_x100 for every point the datum does not hold.
    centres = {tuple(np.round(matrix(o)[:3, 3], 6)) for o in features(objects, "spheres")}
    assert centres == {tuple(np.round([p["x_mm"], p["y_mm"], p["z_mm"]], 6)) for p in res["points"]}
    assert {o["label"] for o in features(objects, "ellipsoids")} == {
        f"{p['id']}_ell95_x100" for p in res["points"] if max(p["sx_mm"], p["sy_mm"], p["sz_mm"]) > 0}

    # The light file: an object per group, holding its points' vertices; one of the ellipsoids, which FreeCAD
    # expands into a solid each (labelled Solid, Solid001, ...: it reads no names of a compound's members).
    (o,) = [o for o in got[light] if o["label"] == "ellipsoids_ell95_x100"]
    assert o["parents"] == ["ellipsoids"]
    solids = [s for s in got[light] if s["parents"] == ["ellipsoids_ell95_x100"]]
    assert len(solids) == len(res["points"]) - 1 and all(s["solids"] == 1 for s in solids)
    # And its spheres: one part, a solid a point.
    (o,) = [o for o in got[light] if o["label"] == "spheres_SMR_D38.1"]
    assert o["parents"] == ["spheres"]
    balls = [s for s in got[light] if s["parents"] == ["spheres_SMR_D38.1"]]
    assert len(balls) == len(res["points"]) and all(s["solids"] == 1 for s in balls)
    for role, group in GROUPS.items():
        members = [p for p in res["points"] if p["role"] == role]
        if members:
            (o,) = [o for o in got[light] if o["type"] == "Part::Feature" and o["label"] == f"{group}_points"]
            assert np.allclose(sorted(map(tuple, o["vertices"])),
                               sorted((p["x_mm"], p["y_mm"], p["z_mm"]) for p in members), atol=1e-9, rtol=0)
    # Its frames share one triad, a part of the three arrows (FreeCAD labels the links to it triad001, ...); each
    # frame is still a group of its own, labelled by the frame and placed as it, holding the triad alone.
    placed = {o["label"]: matrix(o) for o in got[light] if o["parents"] == ["stations"]}
    assert sorted(placed) == sorted(s["id"] for s in res["stations"])
    for frame in placed:
        (triad,) = [o for o in got[light] if o["parents"] == [frame]]
        assert triad["label"].startswith("triad") and triad["type"] in FEATURES, triad
        np.testing.assert_allclose(matrix(triad), np.eye(4), atol=1e-12)
    for s in res["stations"]:
        np.testing.assert_allclose(placed[s["id"]][:3, 3], [s["x_mm"], s["y_mm"], s["z_mm"]], atol=1e-9)
        np.testing.assert_allclose(placed[s["id"]][:3, :3], np.reshape(s["rotation"], (3, 3)), atol=1e-12)

    fit = json.loads((tmp_path / "t.json").read_text())
    source = frames(got[fit_step], "t")["source"]
    np.testing.assert_allclose(source[:3, :3], np.reshape(fit["rotation"], (3, 3)), atol=1e-12)
    np.testing.assert_allclose(source[:3, 3], fit["translation"], atol=1e-9)
    applied = {o["label"]: o for o in features(got[fit_step], "applied")}
    for a in fit["applied"]:
        np.testing.assert_allclose(applied[a["id"]]["vertices"][0], [a["x_mm"], a["y_mm"], a["z_mm"]], atol=1e-9)

    poses = json.loads((tmp_path / "p-res.json").read_text())
    placed = frames(got[pose_step], "poses")
    assert sorted(placed) == sorted(r["id"] for r in poses["readings"])
    for r in poses["readings"]:
        np.testing.assert_allclose(placed[r["id"]][:3, :3], np.reshape(r["rotation"], (3, 3)), atol=1e-12)
        np.testing.assert_allclose(placed[r["id"]][:3, 3], [r["x_mm"], r["y_mm"], r["z_mm"]], atol=1e-9)
