"""A report as one self-contained HTML page: headings, key-value lists,
tables and figures (PNG, inline as data URIs), styled for screen and print.
No scripts, no external resources: it opens anywhere and prints as seen."""

from __future__ import annotations

import base64
import html
import io
from dataclasses import dataclass, field
from typing import Any, List, Optional, Sequence

from ..io import numbers

#: Rows a table shows before it says how many more the results file holds.
ROWS = 500

STYLE = """
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 2em auto; max-width: 70em; color: #222; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; }
h2 { font-size: 1.2em; border-bottom: 1px solid #999; margin-top: 1.6em; }
p.provenance { color: #555; margin-top: 0; }
.verdict { font-weight: bold; padding: 0.4em 0.8em; display: inline-block; border-radius: 0.2em; }
.passed { background: #d9f2d9; color: #1b5e20; }
.failed { background: #ffc7ce; color: #9c0006; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.15em 0.5em; }
th { background: #eee; text-align: left; }
td.number { text-align: right; font-variant-numeric: tabular-nums; }
td.flagged { background: #ffc7ce; color: #9c0006; }
table.fields th { width: 16em; }
figure { margin: 1em 0; page-break-inside: avoid; }
figure img { max-width: 100%; }
figcaption { font-size: 0.85em; color: #444; }
p.more { font-size: 0.85em; color: #555; }
@media print { body { margin: 0; max-width: none; } h2 { page-break-after: avoid; } }
"""


def _numeric(value: Any) -> bool:
    """Text that is a number (formatted before it came): aligned as one."""
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return isinstance(value, str)


@dataclass
class Page:
    """A report page, built part by part in reading order."""

    title: str
    provenance: Optional[dict] = None
    parts: List[str] = field(default_factory=list)

    def heading(self, text: str) -> None:
        self.parts.append(f"<h2>{html.escape(text)}</h2>")

    def paragraph(self, text: str) -> None:
        self.parts.append(f"<p>{html.escape(text)}</p>")

    def verdict(self, text: str, passed: Optional[bool]) -> None:
        kind = "" if passed is None else " passed" if passed else " failed"
        self.parts.append(f'<p class="verdict{kind}">{html.escape(text)}</p>')

    def fields(self, values: Sequence[tuple]) -> None:
        """A key-value list: (label, value[, name, unit]) per line, the
        value shown by `numbers.text` under its name and unit."""
        rows = []
        for label, value, *how in values:
            rows.append(f"<tr><th>{html.escape(label)}</th><td>{html.escape(numbers.text(value, *how))}</td></tr>")
        self.parts.append(f'<table class="fields">{"".join(rows)}</table>')

    def table(self, columns: Sequence[tuple], rows: Sequence[dict], flag: Optional[float] = None,
              total: Optional[int] = None) -> None:
        """A table: `columns` as (key, heading, unit) over `rows` of dicts;
        cells of normalised residuals (keys w or w_*) beyond `flag`
        highlighted; at most ROWS rows shown, and how many more there are
        (of `total`, if the rows given are a selection)."""
        head = "".join(f"<th>{html.escape(h)}</th>" for _, h, _ in columns)
        body = []
        for row in rows[:ROWS]:
            cells = []
            for key, _, unit in columns:
                value = row.get(key)
                real = isinstance(value, (int, float)) and not isinstance(value, bool)
                number = real or _numeric(value)
                flagged = flag is not None and real and (key == "w" or key.startswith("w_")) and abs(value) > flag
                kind = " ".join(k for k, on in (("number", number), ("flagged", flagged)) if on)
                shown = html.escape(numbers.text(value, key, unit))
                cells.append(f'<td class="{kind}">{shown}</td>' if kind else f"<td>{shown}</td>")
            body.append(f"<tr>{''.join(cells)}</tr>")
        self.parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>")
        total = len(rows) if total is None else total
        if total > min(len(rows), ROWS):
            self.parts.append(f'<p class="more">{min(len(rows), ROWS)} of {total} rows shown; the results file '
                              "holds them all.</p>")

    def figure(self, figure: Any, caption: str) -> None:
        """A matplotlib figure as an inline PNG with its caption (the figure
        is closed)."""
        import matplotlib.pyplot as plt

        buffer = io.BytesIO()
        figure.savefig(buffer, format="png", dpi=110)
        plt.close(figure)
        data = base64.b64encode(buffer.getvalue()).decode("ascii")
        self.parts.append(f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
                          f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    def render(self) -> str:
        where = ""
        if self.provenance:
            p = self.provenance
            where = (f'<p class="provenance">metronet {html.escape(str(p.get("metronet", "")))}, input '
                     f'{html.escape(str(p.get("input", "")))}, written {html.escape(str(p.get("written_utc", "")))}'
                     "</p>")
        return ('<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
                f"<title>{html.escape(self.title)}</title><style>{STYLE}</style></head><body>"
                f"<h1>{html.escape(self.title)}</h1>{where}{''.join(self.parts)}</body></html>\n")
