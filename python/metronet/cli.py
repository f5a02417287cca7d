"""The `metronet` command line. Calls only the public API and the adapters.
Exit status: 0 done, 2 bad input, 3 the data cannot determine the answer."""

from __future__ import annotations

import argparse
import sys
import traceback
from pathlib import Path
from typing import List, Optional

from .errors import ConvergenceError, InputError, MetronetError


def _transform(args: argparse.Namespace) -> int:
    from . import documents, transform_doc

    path = Path(args.input)
    out = Path(args.output) if args.output else documents_default(path)
    # Refuse a bad output path before any work is done.
    from .output import check_target

    documents._kind(out)
    check_target(out, [path], args.force)
    doc = documents.load(path, "transform")
    res = transform_doc.run(doc, args.model, args.method)
    if not res["converged"]:
        raise ConvergenceError(f"{path}: the fit did not converge ({res['termination']} after "
                               f"{res['iterations']} iterations)")
    documents.save(out, res, transform_doc.sheets, [path], args.force)
    _print_transform(res, out)
    return 0


def documents_default(path: Path) -> Path:
    from .output import default_output

    return default_output(path)


def _print_transform(res: dict, out: Optional[Path]) -> None:
    s0 = "n/a (dof 0)" if res["sigma0"] is None else f"{res['sigma0']:.4f}"
    print(f"{res['model']} by {res['method']}: sigma0 {s0}, dof {res['dof']}, "
          f"{res['iterations']} iterations ({res['termination']})")
    print(f"  scale {res['scale']:.9f}   translation [{', '.join(f'{t:.4f}' for t in res['translation'])}] mm")
    worst = max(res["points"], key=lambda p: sum(v * v for v in p["residual_target_mm"]))
    norm = sum(v * v for v in worst["residual_target_mm"]) ** 0.5
    print(f"  largest target residual {norm:.4f} mm at {worst['id']}")
    if out:
        print(f"  results: {out}")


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


def _demo(args: argparse.Namespace) -> int:
    from . import documents, templates, transform_doc

    folder = Path(args.dir)
    folder.mkdir(parents=True, exist_ok=True)
    survey = folder / "transform.xlsx"
    if not survey.exists() or args.force:
        templates.write("transform", survey)
    print(f"1. survey workbook: {survey} ([LiZhaoLin2015] Table 2, two tracker stations, six common points)")
    doc = documents.load(survey, "transform")
    res = transform_doc.run(doc)
    print("2. station transformation:")
    _print_transform(res, None)
    for name in ("transform-results.xlsx", "transform-results.json"):
        documents.save(folder / name, res, transform_doc.sheets, [survey], force=True)
        print(f"3. results: {folder / name}")
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="metronet", description="Large-scale dimensional metrology.")
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="run the bundled example end to end")
    d.add_argument("dir", nargs="?", default="metronet-demo", help="output folder (default metronet-demo)")
    d.add_argument("--force", action="store_true", help="rewrite the survey workbook")
    d.set_defaults(run=_demo)

    t = sub.add_parser("template", help="write an empty Excel template with example rows")
    t.add_argument("kind", choices=["transform"])
    t.add_argument("output", metavar="OUT.xlsx")
    t.add_argument("--force", action="store_true", help="overwrite an existing file")
    t.set_defaults(run=_template)

    f = sub.add_parser("transform", help="best-fit transformation between two frames")
    f.add_argument("input", metavar="IN.(json|xlsx)")
    f.add_argument("-o", "--output", metavar="OUT.(json|xlsx)", help="default: IN-results with the input's kind")
    f.add_argument("--model", choices=["rigid", "similarity", "affine"], help="override the settings table")
    f.add_argument("--method", choices=["ls", "wls", "wtls"], help="override the settings table")
    f.add_argument("--force", action="store_true", help="overwrite an existing output file")
    f.set_defaults(run=_transform)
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
    except Exception:
        traceback.print_exc()
        print("metronet: internal error; please report it with the traceback above", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
