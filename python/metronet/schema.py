"""The tables of metronet's documents (DATAMODEL.md), declared once. The
readers, the validation, the Excel templates and the docs all derive from
these declarations."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Tuple


@dataclass(frozen=True)
class Column:
    name: str
    #: "text", "number", "int", "bool" or "choice"
    kind: str
    required: bool = False
    help: str = ""
    choices: Tuple[str, ...] = ()
    #: numbers must be > 0 (standard deviations, counts)
    positive: bool = False


@dataclass(frozen=True)
class Table:
    name: str
    columns: Tuple[Column, ...]
    help: str = ""
    required: bool = True
    #: the column whose values must be unique, if any
    key: Optional[str] = "id"

    def column(self, name: str) -> Column:
        return next(c for c in self.columns if c.name == name)


@dataclass(frozen=True)
class Setting:
    key: str
    kind: str
    default: object
    help: str = ""
    choices: Tuple[str, ...] = ()


@dataclass(frozen=True)
class DocumentSchema:
    kind: str
    tables: Tuple[Table, ...]
    settings: Tuple[Setting, ...] = field(default_factory=tuple)
    #: text of the note on units and conventions shown in templates
    note: str = ""

    def table(self, name: str) -> Table:
        return next(t for t in self.tables if t.name == name)


def _point_columns(with_sigma: bool) -> Tuple[Column, ...]:
    cols = [
        Column("id", "text", True, "point name, matched between the tables"),
        Column("x_mm", "number", True, "x coordinate, mm"),
        Column("y_mm", "number", True, "y coordinate, mm"),
        Column("z_mm", "number", True, "z coordinate, mm"),
    ]
    if with_sigma:
        cols += [
            Column(f"s_{a}_mm", "number", False, f"standard deviation of one reading of {a}, mm", positive=True)
            for a in "xyz"
        ]
        cols.append(Column("n", "int", False, "readings averaged (sigma of the mean = s / sqrt(n)); default 1",
                           positive=True))
    return tuple(cols)


TRANSFORM = DocumentSchema(
    kind="transform",
    tables=(
        Table("source", _point_columns(True), "common points measured in the source frame"),
        Table("target", _point_columns(True), "the same points measured in the target frame"),
        Table("apply", _point_columns(True), "further source-frame points to carry into the target frame",
              required=False),
    ),
    settings=(
        Setting("model", "choice", "similarity", "rigid (6), similarity (7) or affine (12 parameters)",
                ("rigid", "similarity", "affine")),
        Setting("method", "choice", "wtls",
                "ls: errors in target, unit weights; wls: errors in target, weighted; "
                "wtls: errors in both frames (errors-in-variables)", ("ls", "wls", "wtls")),
        Setting("max_iterations", "int", 100, "solver iteration limit"),
        Setting("tolerance", "number", 1e-12, "largest dimensionless parameter step at convergence"),
    ),
    note=(
        "Units: millimetres. Model: target = S * source + T (S = s R for similarity, R for rigid, general "
        "3x3 for affine). Standard deviations are one sigma; a table without s_*_mm columns gets sigma = 1 mm. "
        "Points are matched by id. Residual = measured minus adjusted."
    ),
)

DOCUMENTS = {TRANSFORM.kind: TRANSFORM}
