"""The network document's results as a workbook (docs/datamodel.md): the
core's result tables as sheets, the histogram of the normalised residuals,
and the charts."""

from __future__ import annotations

import math
from typing import Any, Dict, List

import numpy as np

from .. import _core

#: The sheets of a results workbook: (sheet, the results' table), in order.
SHEETS = (("Summary", "summary"), ("Points", "points"), ("Stations", "stations"), ("Observations", "observations"),
          ("ScaleBars", "scale_bars"), ("HeightDifferences", "height_differences"), ("Rejected", "rejected"),
          ("Downweighted", "downweighted"))


def sheets(res: Dict[str, Any]) -> list:
    """The results workbook's sheets: (name, table); the Summary with the
    warnings."""
    out = [("Summary", with_warnings(res["summary"].record(), res))]
    out += [(sheet, res[name]) for sheet, name in SHEETS[1:5]]
    out.append(("Histogram", histogram(res["observations"])))
    out += [(sheet, res[name]) for sheet, name in SHEETS[5:] if name in res and len(res[name])]
    return out


def with_warnings(summary: Dict[str, Any], res: Dict[str, Any]) -> Any:
    """A summary record: the results' provenance (metronet's version, the
    input, when written) where they have one, the summary's fields, and
    every warning as a field of its own."""
    from ..io.tables import record

    warnings = res.get("warnings", [])
    return record("summary", {**res.get("provenance", {}), **summary,
                              **{f"warning_{k + 1}": w for k, w in enumerate(warnings)}})


def histogram(observations) -> Any:
    """Counts of the normalised residuals in bins of 0.25, and the counts
    N(0, 1) would give (a table: w, count, expected)."""
    columns = [c for c in observations.columns if c.startswith("w_")]
    w = np.concatenate([observations.column(c) for c in columns]) if columns else np.zeros(0)
    w = w[~np.isnan(w)]
    edges = np.arange(-5.0, 5.01, 0.25)
    counts, _ = np.histogram(np.clip(w, -4.999, 4.999), edges)
    centres = (edges[:-1] + edges[1:]) / 2
    expected = len(w) * 0.25 * np.exp(-centres**2 / 2) / math.sqrt(2 * math.pi)
    return _core.Table("histogram", {"w": centres, "count": counts.astype(np.int64), "expected": expected})


def charts(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    """The results workbook's charts: standard deviations along the track and
    the distribution of normalised residuals."""
    return [
        {"title": "standard deviations of the points along the track", "x": ("Points", "x_mm"),
         "y": [("Points", c, c) for c in ("sx_mm", "sy_mm", "sz_mm")], "x_title": "x, mm", "y_title": "mm"},
        {"title": "normalised residuals w", "type": "column", "x": ("Histogram", "w"),
         "y": [("Histogram", "count", "count"), ("Histogram", "expected", "N(0, 1)")], "x_title": "w",
         "y_title": "count"},
    ]
