"""`metronet demo`: the rocket-sled field test end to end, and the other examples."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..errors import InputError
from .simulate import whole

#: Every file the demo writes into its folder.
FILES = ("rocket-sled.xlsx", "rocket-sled-results.xlsx", "rocket-sled-results.json", "error-along-track.png",
         "residuals.png", "rocket-sled-report.html", "transform.xlsx", "transform-results.json", "laser-target.json",
         "laser-target-results.json", "rocket-sled.step")


class _Steps:
    """A progress display: one line a step, with its time."""

    def __init__(self, total: int):
        self.total, self.n = total, 0

    def __call__(self, what: str, fn, *args, **kw):
        self.n += 1
        print(f"[{self.n}/{self.total}] {what} ...", end=" ", flush=True)
        t0 = time.perf_counter()
        out = fn(*args, **kw)
        print(f"done ({time.perf_counter() - t0:.1f} s)")
        return out


def run(args: argparse.Namespace) -> int:
    from .. import cad as cad_module
    from .. import network, simulate
    from ..documents import network as network_document
    from ..documents import pose as pose_document
    from ..documents import transform as transform_document
    from ..errors import MissingExtraError
    from ..io import files, plots, templates
    from ..io.output import write_atomic
    from ..io.tables import plain

    folder = Path(args.dir)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder}: a file, not a folder")
    there = [f for f in FILES if (folder / f).exists()]
    if there and not args.force:
        raise InputError(f"{folder}: the demo would overwrite {', '.join(there)}; use --force, or another folder")
    folder.mkdir(parents=True, exist_ok=True)
    step_file = folder / "rocket-sled.step"
    try:
        cad_module.kind_of(step_file)
        cad = None
    except MissingExtraError as e:
        cad = f"STEP export skipped: {e}"
    step = _Steps(8 if cad else 9)
    survey = folder / "rocket-sled.xlsx"
    doc = step("simulating [LiQuLi2020]'s rocket-sled field test (1000 markers, 3 km)",
               simulate.rocket_sled_tables, markers=1000, seed=args.seed)
    step(f"writing the survey workbook {survey}", files.save_document, survey, doc, force=args.force)
    net = step("reading the workbook back", network.load_network, survey)
    result = step("adjusting the network (sphere, refraction, track datum)", net.adjust)
    res = result.results()
    outputs = [folder / "rocket-sled-results.xlsx", folder / "rocket-sled-results.json"]

    def write_results():
        for out in outputs:
            files.save(out, res, network_document.sheets, [survey], force=args.force,
                       charts=network_document.charts)

    step("writing the results workbook and JSON", write_results)
    truth = doc["truth"].rows()
    made = step("plotting", plots.network_plots, plain(res), truth, folder)

    def write_report():
        from .. import report

        page = folder / "rocket-sled-report.html"
        try:
            report.check(page)
        except MissingExtraError:
            print("(matplotlib not installed: no report; pip install metronet[plot])", end=" ")
            return
        write_atomic(page, report.writer("network", files.with_provenance(res, [survey]), survey.name), args.force)
        made.append(page)

    step("writing the HTML report", write_report)

    def examples():
        transform_survey = folder / "transform.xlsx"
        templates.copy("transform", transform_survey)
        fit = transform_document.run(files.load(transform_survey, "transform"))
        files.save(folder / "transform-results.json", fit, transform_document.sheets, [transform_survey],
                   force=args.force)
        pose_survey = folder / "laser-target.json"
        files.save_document(pose_survey, simulate.laser_target(seed=args.seed), force=args.force)
        poses = pose_document.run(files.load(pose_survey, "pose"))
        files.save(folder / "laser-target-results.json", poses, pose_document.sheets, [pose_survey],
                   force=args.force)
        return fit, poses

    fit, poses = step("the station transformation and laser-target examples", examples)
    if not cad:
        export = cad_module.writer(step_file, res, "rocket-sled", cad_module.Options(sphere_mm=38.1))
        step(f"exporting the points and frames to STEP {step_file}", write_atomic, step_file, export, args.force)
        made.append(step_file)
        cad = f"{len(net.point_ids)} points (38.1 mm spheres) and {len(net.station_ids)} station frames: {step_file}"
    s = result.summary
    errors = [abs(b["error_mm"]) for b in result.scale_bars_table()]
    print()
    print(f"rocket sled: {s['unknowns']} unknowns, {s['observations']} observations, {s['iterations']} iterations; "
          f"sigma0 {s['sigma0']:.3f}, global test {'passed' if s['global_test_passed'] else 'FAILED'}")
    print(f"  scale-bar checks: largest error {max(errors):.3f} mm over {len(errors)} bars")
    print(f"  against the simulation's truth: largest error {plots.largest_truth_error(plain(res), truth):.2f} mm")
    print(f"station transformation ([LiZhaoLin2015] Table 2): sigma0 {fit['sigma0']:.3f}, scale {fit['scale']:.8f}")
    print(f"laser target: delta_alpha {poses['delta_alpha_deg']:.4f} deg from {len(poses['readings'])} poses")
    print(f"CAD: {cad}")
    print("files:")
    for f in [survey, *outputs, *made, folder / "transform-results.json", folder / "laser-target-results.json"]:
        print(f"  {f}")
    return 0


def register(sub) -> None:
    d = sub.add_parser("demo", help="the rocket-sled field test end to end, and the other examples")
    d.add_argument("dir", nargs="?", default="metronet-demo", help="output folder (default metronet-demo)")
    d.add_argument("--seed", type=whole, default=1, help="simulation seed")
    d.add_argument("--force", action="store_true", help="overwrite the demo's files in DIR")
    d.set_defaults(run=run)
