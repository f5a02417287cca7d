"""Reports people read: one self-contained HTML page per result (`--report
OUT.html` on adjust, transform and pose) with the summary, tables and
figures. Imports matplotlib (the `plot` extra) only when a report is
written; may not import the command line."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Dict

from ..errors import InputError, require_extra

SUFFIXES = (".html", ".htm")
TITLES = {"network": "Network adjustment", "plan": "Pre-analysis", "transform": "Station transformation",
          "pose": "Laser-target poses"}


def check(out: Path) -> None:
    """Refuse a report's file name or a missing extra before any work."""
    if Path(out).suffix.lower() not in SUFFIXES:
        raise InputError(f"{out}: --report writes HTML ({', '.join(SUFFIXES)})")
    require_extra("matplotlib", "an HTML report", extra="plot")


def writer(kind: str, results: Dict[str, Any], name: str) -> Callable[[Path], None]:
    """What writes the report of `results` of `kind` (network, plan,
    transform, pose) on the input `name`."""
    from . import network, pose, transform

    build = {"network": network.page, "plan": network.page, "transform": transform.page, "pose": pose.page}[kind]
    text = build(results, f"{TITLES[kind]}: {name}").render()
    return lambda tmp: Path(tmp).write_text(text, encoding="utf-8")
