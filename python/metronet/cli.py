"""The `metronet` command line. Calls only the public API and the adapters.
Exit status: 0 done, 2 bad input, 3 the data cannot determine the answer."""

from __future__ import annotations

import argparse
import sys
import traceback
from pathlib import Path
from typing import List, Optional

from .errors import ConvergenceError, InputError, MetronetError


def _paths(args: argparse.Namespace):
    """The input, the output (default IN-results with the input's kind) and
    the STEP file if asked for, each refused before any work if unusable."""
    from . import documents
    from .output import check_target, default_output

    path = Path(args.input)
    out = Path(args.output) if args.output else default_output(path)
    documents.check_suffix(out)
    check_target(out, [path], args.force)
    step = Path(args.step) if getattr(args, "step", None) else None
    if step:
        # Its suffix (.step, .stp) cannot be the results file's (.json, .xlsx).
        _check_export(step, "STEP", "--step", path, args.force)
    return path, out, step


def _check_export(out: Path, kind: str, what: str, source: Path, force: bool) -> None:
    """Refuse a CAD output before any work: a suffix not of `kind`, a file in
    the way, a missing extra."""
    from . import cad
    from .output import check_target

    cad.expect(out, kind, what)
    check_target(out, [source], force)
    cad.kind_of(out)


def _save(args: argparse.Namespace, path: Path, out: Path, step: Optional[Path], res: dict, sheets,
          charts=None) -> None:
    """The results file, and the STEP file if asked for, written together."""
    from . import cad, documents
    from .output import write_together

    outputs = [(out, documents.results_writer(out, res, sheets, charts))]
    if step:
        outputs.append((step, cad.writer(step, res, path.stem, _cad_options(args), str(path))))
    write_together(outputs)
    if step:
        print(f"  STEP: {step}")


def _cad_options(args: argparse.Namespace):
    from . import cad

    return cad.Options(schema=args.schema, sphere_mm=args.sphere, ellipsoid_scale=args.ellipsoids,
                       axis_mm=args.axis_length)


def _cad_arguments(c: argparse.ArgumentParser, step: bool = True) -> None:
    g = c.add_argument_group("CAD export (pip install metronet[cad])")
    if step:
        g.add_argument("--step", metavar="OUT.step", help="also write the points and frames as STEP for CAD")
    g.add_argument("--schema", choices=["AP242", "AP214"], default="AP242", help="STEP application protocol")
    g.add_argument("--sphere", type=float, metavar="MM", help="STEP: a sphere of this diameter at every point "
                   "(an SMR: 38.1)")
    g.add_argument("--ellipsoids", type=float, nargs="?", const=1.0, metavar="SCALE",
                   help="STEP: every point's confidence ellipsoid, its semi-axes multiplied by SCALE (default 1)")
    g.add_argument("--axis-length", type=float, default=100.0, metavar="MM", help="frames' axes, mm (default 100)")


def _export(args: argparse.Namespace) -> int:
    from . import cad, scene
    from .output import write_atomic

    path = Path(args.results)
    out = Path(args.output) if args.output else path.with_suffix({"step": ".step", "dxf": ".dxf",
                                                                   "points": ".csv"}[args.kind])
    expected = {"step": "STEP", "dxf": "DXF", "points": "point list"}[args.kind]
    _check_export(out, expected, f"export {args.kind}", path, args.force)
    write_atomic(out, cad.writer(out, scene.read(path), path.stem, _cad_options(args), str(path)))
    print(f"{expected} of {path} -> {out}")
    return 0


def _transform(args: argparse.Namespace) -> int:
    from . import documents, transform_doc

    path, out, step = _paths(args)
    doc = documents.load(path, "transform")
    res = transform_doc.run(doc, args.model, args.method, args.snooping)
    if not res["converged"]:
        raise ConvergenceError(f"{path}: the fit did not converge ({res['termination']} after "
                               f"{res['iterations']} iterations)")
    _save(args, path, out, step, res, transform_doc.sheets)
    _print_transform(res, out)
    return 0


def _print_transform(res: dict, out: Optional[Path]) -> None:
    s0 = "n/a (dof 0)" if res["sigma0"] is None else f"{res['sigma0']:.4f}"
    print(f"{res['model']} by {res['method']}: sigma0 {s0}, dof {res['dof']}, "
          f"{res['iterations']} iterations ({res['termination']})")
    print(f"  scale {res['scale']:.9f}   translation [{', '.join(f'{t:.4f}' for t in res['translation'])}] mm")
    worst = max(res["points"], key=lambda p: sum(v * v for v in p["residual_target_mm"]))
    norm = sum(v * v for v in worst["residual_target_mm"]) ** 0.5
    print(f"  largest target residual {norm:.4f} mm at {worst['id']}")
    for r in res.get("rejected", []):
        print(f"  rejected ({r['round']}): point {r['id']}, misclosure {r['misclosure_norm_mm']:.4f} mm, "
              f"{res['test']} statistic {r['statistic']:.1f} > {r['critical']:.1f}")
    if out:
        print(f"  results: {out}")


def _adjust(args: argparse.Namespace) -> int:
    from . import network

    path, out, step = _paths(args)
    net = network.load_network(path)
    result = net.adjust(datum=args.datum, weighting=args.weighting, earth_model=args.earth_model,
                        snooping=args.snooping, robust=args.robust)
    s = result.summary
    if not s["converged"]:
        raise ConvergenceError(f"{path}: the adjustment did not converge in {s['iterations']} iterations "
                               f"(cost history {', '.join(f'{c:.6g}' for c in s['cost_history'][-4:])})")
    res = result.to_dict()
    _save(args, path, out, step, res, network.sheets, network.charts)
    test = "passed" if s["global_test_passed"] else "FAILED"
    print(f"network: {len(net.station_ids)} stations, {len(net.point_ids)} points, {s['observations']} observations, "
          f"{s['unknowns']} unknowns")
    print(f"  datum {s['datum']}, weighting {s['weighting']}, earth {s['earth_model']}: {s['iterations']} iterations")
    print(f"  sigma0 {s['sigma0']:.4f}, dof {s['dof']}, chi2 {s['chi2']:.1f} in [{s['chi2_lower']:.1f}, "
          f"{s['chi2_upper']:.1f}]: global test {test}")
    for r in res.get("rejected", []):
        where = r.get("station", "") + " -> " + r.get("point", r.get("scale_bar", ""))
        print(f"  rejected ({r['round']}): {where} {r['component']}: {r['reason']}")
    if "downweighted" in res:
        rs = res["summary"]
        settled = "" if rs["robust_converged"] else " (the weights had not settled: read with care)"
        print(f"  robust ({rs['robust']}, k {rs['robust_k']}): {rs['robust_rounds']} adjustments{settled}, "
              f"{len(res['downweighted'])} observation components below half weight")
        for r in sorted(res["downweighted"], key=lambda r: r["factor"])[:10]:
            print(f"    {r['station']} -> {r['point']} {r['component']}: weight x {r['factor']:.3g} (w {r['w']:.1f})")
    for bar in res["scale_bars"]:
        print(f"  scale bar {bar['id']}: error {bar['error_mm']:+.4f} mm (sigma {bar['sigma_mm']:.4f})")
    print(f"  results: {out}")
    return 0


def _plan(args: argparse.Namespace) -> int:
    from . import network

    path, out, step = _paths(args)
    net = network.load_network(path, planned=True)
    result = net.plan(datum=args.datum, earth_model=args.earth_model)
    res = result.to_dict()
    _save(args, path, out, step, res, network.sheets, network.charts)
    s = res["summary"]
    free = [(p, max(p["sx_mm"], p["sy_mm"], p["sz_mm"])) for p in res["points"]]
    worst = max(free, key=lambda x: x[1])
    rms = (sum(p["sx_mm"] ** 2 + p["sy_mm"] ** 2 + p["sz_mm"] ** 2 for p, _ in free) / (3 * len(free))) ** 0.5
    print(f"pre-analysis: {len(net.station_ids)} stations, {len(net.point_ids)} points, {s['observations']} planned "
          f"observation components, {s['unknowns']} unknowns, dof {s['dof']}")
    print(f"  datum {s['datum']}, earth {s['earth_model']}; standard deviations a priori (the instruments' "
          "specifications taken as right)")
    print(f"  expected point sd: RMS {rms:.4f} mm, largest {worst[1]:.4f} mm at {worst[0]['id']}")
    if res["unchecked"]:
        print(f"  {len(res['unchecked'])} planned observation components nothing would check, e.g. "
              f"{res['unchecked'][0]}")
    print(f"  results: {out}")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from . import documents, network, pose_doc

    if args.case == "laser-target":
        doc = pose_doc.simulate(seed=args.seed)
        documents.save_document(Path(args.output), doc, args.force)
        print(f"laser-target readings: {len(doc['readings'])} poses -> {args.output}")
        return 0
    doc = network.simulate_rocket_sled(markers=args.markers, spacing_m=args.spacing, seed=args.seed,
                                       noise=args.noise, repeats=args.repeats,
                                       temporary_offset_m=args.temporary_offset)
    documents.save_document(Path(args.output), doc, args.force)
    print(f"rocket-sled survey: {len(doc['stations'])} stations, {len(doc['points'])} points, "
          f"{len(doc['observations'])} observations -> {args.output}")
    return 0


def _pose(args: argparse.Namespace) -> int:
    from . import documents, pose_doc

    path, out, step = _paths(args)
    res = pose_doc.run(documents.load(path, "pose"))
    _save(args, path, out, step, res, pose_doc.sheets)
    print(f"laser target: {len(res['readings'])} poses, delta_alpha {res['delta_alpha_deg']:.5f} deg "
          f"(sd {res['s_delta_alpha_deg']:.5f})")
    worst = max(res["readings"], key=lambda r: r["s_yaw_deg"])
    print(f"  largest yaw sd {worst['s_yaw_deg']:.5f} deg at {worst['id']}; results: {out}")
    cal = res.get("calibration")
    if cal and cal["sigma0"] > 3.0:
        print(f"  warning: the calibration's sigma0 is {cal['sigma0']:.1f}: the prism readings do not fit their "
              "stated s_prism_mm; look for a bad pose before trusting delta_alpha", file=sys.stderr)
    return 0


def _template(args: argparse.Namespace) -> int:
    from . import templates
    from .output import check_target, write_atomic

    out = Path(args.output)
    if out.suffix.lower() != ".xlsx":
        raise InputError(f"{out}: a template is an .xlsx workbook")
    check_target(out, [], args.force)
    write_atomic(out, lambda tmp: templates.write(args.kind, tmp))
    print(f"{args.kind} template written to {out}")
    return 0


class _Steps:
    """A progress display: one line a step, with its time."""

    def __init__(self, total: int):
        self.total, self.n = total, 0

    def __call__(self, what: str, fn, *args, **kw):
        import time

        self.n += 1
        print(f"[{self.n}/{self.total}] {what} ...", end=" ", flush=True)
        t0 = time.perf_counter()
        out = fn(*args, **kw)
        print(f"done ({time.perf_counter() - t0:.1f} s)")
        return out


def _demo(args: argparse.Namespace) -> int:
    from . import cad as cad_module
    from . import documents, network, plots, pose_doc, templates, transform_doc
    from .errors import MissingExtraError
    from .output import write_atomic

    folder = Path(args.dir)
    folder.mkdir(parents=True, exist_ok=True)
    step_file = folder / "rocket-sled.step"
    try:
        cad_module.kind_of(step_file)
        cad = None
    except MissingExtraError as e:
        cad = f"STEP export skipped: {e}"
    step = _Steps(7 if cad else 8)
    survey = folder / "rocket-sled.xlsx"
    doc = step("simulating [LiQuLi2020]'s rocket-sled field test (1000 markers, 3 km)",
               network.simulate_rocket_sled, markers=1000, seed=args.seed)
    step(f"writing the survey workbook {survey}", documents.save_document, survey, doc, force=True)
    net = step("reading the workbook back", network.load_network, survey)
    result = step("adjusting the network (sphere, refraction, track datum)", net.adjust)
    res = result.to_dict()
    outputs = [folder / "rocket-sled-results.xlsx", folder / "rocket-sled-results.json"]

    def write_results():
        for out in outputs:
            documents.save(out, res, network.sheets, [survey], force=True, charts=network.charts)

    step("writing the results workbook and JSON", write_results)
    made = step("plotting", plots.network_plots, res, doc.get("truth"), folder)

    def examples():
        transform_survey = folder / "transform.xlsx"
        templates.write("transform", transform_survey)
        fit = transform_doc.run(documents.load(transform_survey, "transform"))
        documents.save(folder / "transform-results.json", fit, transform_doc.sheets, [transform_survey], force=True)
        pose_survey = folder / "laser-target.json"
        documents.save_document(pose_survey, pose_doc.simulate(seed=args.seed), force=True)
        poses = pose_doc.run(documents.load(pose_survey, "pose"))
        documents.save(folder / "laser-target-results.json", poses, pose_doc.sheets, [pose_survey], force=True)
        return fit, poses

    fit, poses = step("the station transformation and laser-target examples", examples)
    if not cad:
        export = cad_module.writer(step_file, res, "rocket-sled", cad_module.Options(sphere_mm=38.1))
        step(f"exporting the points and frames to STEP {step_file}", write_atomic, step_file, export)
        made.append(step_file)
        cad = f"{len(res['points'])} points (38.1 mm spheres) and {len(res['stations'])} station frames: {step_file}"
    s = res["summary"]
    errors = [abs(b["error_mm"]) for b in res["scale_bars"]]
    print()
    print(f"rocket sled: {s['unknowns']} unknowns, {s['observations']} observations, {s['iterations']} iterations; "
          f"sigma0 {s['sigma0']:.3f}, global test {'passed' if s['global_test_passed'] else 'FAILED'}")
    print(f"  scale-bar checks: largest error {max(errors):.3f} mm over {len(errors)} bars")
    if "truth" in doc:
        print(f"  against the simulation's truth: largest error {plots.largest_truth_error(res, doc['truth']):.2f} mm")
    print(f"station transformation ([LiZhaoLin2015] Table 2): sigma0 {fit['sigma0']:.3f}, scale {fit['scale']:.8f}")
    print(f"laser target: delta_alpha {poses['delta_alpha_deg']:.4f} deg from {len(poses['readings'])} poses")
    print(f"CAD: {cad}")
    print("files:")
    for f in [survey, *outputs, *made, folder / "transform-results.json", folder / "laser-target-results.json"]:
        print(f"  {f}")
    return 0


def _document_command(sub, name: str, help: str, run) -> argparse.ArgumentParser:
    """A command that reads a document and writes results: IN, -o OUT, --force."""
    c = sub.add_parser(name, help=help)
    c.add_argument("input", metavar="IN.(json|xlsx)")
    c.add_argument("-o", "--output", metavar="OUT.(json|xlsx)", help="default: IN-results with the input's kind")
    c.add_argument("--force", action="store_true", help="overwrite an existing output file")
    c.set_defaults(run=run)
    return c


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="metronet", description="Large-scale dimensional metrology.")
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="the rocket-sled field test end to end, and the other examples")
    d.add_argument("dir", nargs="?", default="metronet-demo", help="output folder (default metronet-demo)")
    d.add_argument("--seed", type=int, default=1, help="simulation seed")
    d.set_defaults(run=_demo)

    t = sub.add_parser("template", help="write an empty Excel template with example rows")
    t.add_argument("kind", choices=["network", "transform", "pose"])
    t.add_argument("output", metavar="OUT.xlsx")
    t.add_argument("--force", action="store_true", help="overwrite an existing file")
    t.set_defaults(run=_template)

    a = _document_command(sub, "adjust", "adjust a network of laser trackers and total stations", _adjust)
    a.add_argument("--datum", choices=["track", "control", "free"], help="override the settings table")
    a.add_argument("--weighting", choices=["instrument", "type_a", "combined", "lagrange"])
    a.add_argument("--earth-model", choices=["sphere", "flat"])
    a.add_argument("--snooping", action="store_true", default=None,
                   help="reject blunders one at a time by Baarda's w-test (settings: significance, max_rejections)")
    a.add_argument("--robust", choices=["none", "huber", "danish"],
                   help="robust estimation by reweighting (settings: robust_k)")

    pl = _document_command(sub, "plan", "pre-analysis: the expected precision of a planned network from its layout",
                           _plan)
    pl.add_argument("--datum", choices=["track", "control", "free"], help="override the settings table")
    pl.add_argument("--earth-model", choices=["sphere", "flat"])
    _cad_arguments(pl)

    s = sub.add_parser("simulate", help="simulate a survey with known truth")
    s.add_argument("case", choices=["rocket-sled", "laser-target"])
    s.add_argument("output", metavar="OUT.(json|xlsx)")
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--markers", type=int, default=1000)
    s.add_argument("--spacing", type=float, default=3.0, help="marker spacing, m (default 3)")
    s.add_argument("--noise", type=float, default=1.0, help="multiplies the instruments' noise (0: exact)")
    s.add_argument("--repeats", type=int, default=10, help="readings averaged per point (default 10)")
    s.add_argument("--temporary-offset", type=float, default=60.0,
                   help="temporary markers' distance either side of the track, m (default 60)")
    s.add_argument("--force", action="store_true", help="overwrite an existing output file")
    s.set_defaults(run=_simulate)

    _cad_arguments(a)
    _cad_arguments(_document_command(sub, "pose", "laser-target yaw, pitch and roll with their uncertainties", _pose))

    f = _document_command(sub, "transform", "best-fit transformation between two frames", _transform)
    f.add_argument("--model", choices=["rigid", "similarity", "affine"], help="override the settings table")
    f.add_argument("--method", choices=["ls", "wls", "wtls"], help="override the settings table")
    f.add_argument("--snooping", action="store_true", default=None,
                   help="remove common points that do not fit, one at a time (settings: significance, "
                        "max_rejections)")
    _cad_arguments(f)

    e = sub.add_parser("export", help="a results file's points and frames for CAD: STEP, DXF or a point list")
    e.add_argument("kind", choices=["step", "dxf", "points"])
    e.add_argument("results", metavar="RESULTS.(json|xlsx)")
    e.add_argument("-o", "--output", metavar="OUT.(step|dxf|csv|txt)", help="default: RESULTS with the kind's suffix")
    e.add_argument("--force", action="store_true", help="overwrite an existing output file")
    _cad_arguments(e, step=False)
    e.set_defaults(run=_export)
    return p


def _version() -> str:
    from . import __version__

    return f"metronet {__version__}"


def main(argv: Optional[List[str]] = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except MetronetError as e:
        print(f"metronet: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # Output piped into a program that stopped reading (head, less).
        sys.stderr.close()
        return 0
    except OSError as e:  # the machine's, not the data's: a full disk, a file over Excel's limits
        print(f"metronet: error: {e}", file=sys.stderr)
        return 1
    except Exception:
        traceback.print_exc()
        print("metronet: internal error; please report it with the traceback above", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
