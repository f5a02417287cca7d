"""A design study: one pre-analysis per candidate layout of a planned
network (metronet plan --variants), as tasks wherever the scheduler says,
compared in one table. A layout keeps the stations its rows name, each at
its position in the layout (or the network's), and the observations
planned from them; a layout the network cannot determine is reported as
such (its datum defect) and the study goes on."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from .. import _core
from ..errors import InputError, MetronetError, Problem
from .runner import run

#: What the comparison gives per layout, in order.
COLUMNS = ("variant", "stations", "observations", "unknowns", "dof", "rms_sd_mm", "largest_sd_mm",
           "largest_sd_point", "largest_mdb_mm", "unchecked", "status")


@dataclass(frozen=True)
class Shared:
    """The planned network's tables (the core's), and the settings."""

    tables: Tuple[Any, ...]
    settings: Tuple[Tuple[str, Any], ...]


def layouts(doc) -> Dict[str, List[Dict[str, Any]]]:
    """The variants document's layouts: name -> its station rows, in the
    order first given; a station twice in one layout is refused, located."""
    t = doc.tables["variants"]
    out: Dict[str, List[Dict[str, Any]]] = {}
    problems: List[Problem] = []
    for i in range(len(t)):
        row = t.record(i).values
        rows = out.setdefault(row["variant"], [])
        if any(r["station"] == row["station"] for r in rows):
            problems.append(doc.problem("variants", i, "station",
                                        f"station '{row['station']}' twice in layout '{row['variant']}'"))
        rows.append(row)
    if problems:
        raise InputError(f"{doc.file}: {len(problems)} problem(s) in the variants document", problems)
    return out


def _layout(shared: Shared, name: str, stations: List[Dict[str, Any]]) -> Dict[str, Any]:
    """One task: the planned network with this layout's stations, its
    pre-analysis, the comparison's figures (or the reason there are none)."""
    tables = {t.name: t for t in shared.tables}
    keep = {s["station"]: s for s in stations}
    st = tables["stations"]
    ids = st.column("id")
    unknown = [s for s in keep if s not in ids]
    if unknown:
        return _failed(name, stations, f"no station {', '.join(unknown)} in the planned network")
    rows = [i for i, s in enumerate(ids) if s in keep]
    columns = {c: _pick(st.column(c), rows) for c in st.columns}
    for c in ("x_mm", "y_mm", "z_mm", "heading_deg"):
        given = [keep[ids[i]].get(c) for i in rows]
        if any(g is not None and not np.isnan(g) for g in given):
            base = columns.get(c, np.full(len(rows), np.nan))
            columns[c] = np.array([b if g is None or np.isnan(g) else g for b, g in zip(base, given)])
    tables["stations"] = _core.Table("stations", columns, dict(zip(st.columns, st.units)))
    ob = tables["observations"]
    kept = [i for i, s in enumerate(ob.column("station")) if s in keep]
    tables["observations"] = _core.Table("observations", {c: _pick(ob.column(c), kept) for c in ob.columns},
                                         dict(zip(ob.columns, ob.units)))
    try:
        net = _core.Network(list(tables.values()), True)
        res = net.plan(list(shared.settings))
    except MetronetError as e:
        return _failed(name, stations, str(e).splitlines()[0])
    summary = res.table("summary").record()
    points = res.table("points")
    sd = np.column_stack([points.column(c) for c in ("sx_mm", "sy_mm", "sz_mm")])
    largest = np.nanmax(sd, axis=1)
    worst = int(np.nanargmax(largest))
    obs = res.table("observations")
    mdb = [obs.column(c) for c in obs.columns if c.startswith("mdb_") and c.endswith("_mm")]
    return {"variant": name, "stations": len(rows), "observations": summary["observations"],
            "unknowns": summary["unknowns"], "dof": summary["dof"],
            "rms_sd_mm": float(np.sqrt(np.nanmean(sd ** 2))), "largest_sd_mm": float(largest[worst]),
            "largest_sd_point": points.column("id")[worst],
            "largest_mdb_mm": float(np.nanmax(np.concatenate(mdb))) if mdb else None,
            "unchecked": len(res.table("unchecked").values()), "status": "ok"}


def _pick(values, rows: List[int]):
    return values[rows] if isinstance(values, np.ndarray) else [values[i] for i in rows]


def _failed(name: str, stations, reason: str) -> Dict[str, Any]:
    return {**{c: None for c in COLUMNS}, "variant": name, "stations": len(stations), "status": reason}


def plan_variants(network, variants: Dict[str, List[Dict[str, Any]]], *, scheduler: Optional[str] = None,
                  progress: bool = True, **settings: Any) -> List[Dict[str, Any]]:
    """The pre-analysis of each layout of `network` (a planned
    metronet.Network), `variants` as `layouts` reads them: one row of
    COLUMNS per layout, in the order given."""
    if not network.planned:
        raise ValueError("plan_variants needs a network loaded with planned=True")
    shared = Shared(tuple(network.tables), tuple(network.settings_for("plan", settings)))
    names = list(variants)
    out: List[Optional[Dict[str, Any]]] = [None] * len(names)
    for i, row in run(_layout, shared, [(n, variants[n]) for n in names], scheduler=scheduler,
                      label=f"pre-analysis, {len(names)} layouts", progress=progress):
        out[i] = row
    return out
