"""The metronet error hierarchy. Every error a user can cause is a
`MetronetError`; its `exit_code` is what the command line returns
(2 bad input, 3 the data cannot determine the answer, 4 an optional extra
is not installed)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence


@dataclass(frozen=True)
class Problem:
    """One located problem in an input: file, table (sheet), row, column."""

    message: str
    file: Optional[str] = None
    table: Optional[str] = None
    row: Optional[int] = None
    column: Optional[str] = None
    #: zero-based index of the point in the arrays given to the API
    index: Optional[int] = None
    #: "row" in a spreadsheet, "record" in a JSON list
    row_label: str = "row"

    def __str__(self) -> str:
        where = []
        if self.file:
            where.append(str(self.file))
        if self.table:
            where.append(f"table '{self.table}'")
        if self.row is not None:
            where.append(f"{self.row_label} {self.row}")
        if self.column:
            where.append(f"column '{self.column}'")
        if self.index is not None:
            where.append(f"point {self.index}")
        return f"{', '.join(where)}: {self.message}" if where else self.message


class MetronetError(Exception):
    """Base of every metronet error."""

    exit_code = 1


class InputError(MetronetError):
    """Bad input: every problem found, each located."""

    exit_code = 2

    def __init__(self, message: str, problems: Sequence[Problem] = ()):
        self.problems = list(problems)
        lines = [message] + [f"  - {p}" for p in self.problems]
        super().__init__("\n".join(lines))


class UndeterminedError(MetronetError):
    """The data cannot determine the answer: too few points, a datum defect,
    a singular normal matrix. `free_motions` names what is left free."""

    exit_code = 3

    def __init__(self, message: str, free_motions: Sequence[str] = ()):
        self.free_motions = list(free_motions)
        super().__init__(message)


class ConvergenceError(MetronetError):
    """The solver stopped without converging."""

    exit_code = 3


class MissingExtraError(MetronetError):
    """An optional part of metronet (an extra) is not installed."""

    exit_code = 4


def require_extra(module: str, purpose: str):
    """Import `module` of the `cad` extra, or raise MissingExtraError saying
    how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise MissingExtraError(f"{purpose} needs {module} ({e}); install it with: pip install metronet[cad] "
                                "(on Debian or Ubuntu cadquery also needs the system libraries libgl1 and "
                                "libx11-6)") from None


class InternalError(MetronetError):
    """A defect in metronet itself; please report it."""

    exit_code = 1


#: The class each core error variant maps to (tested to be complete).
CORE_KINDS = {
    "ShapeMismatch": InputError,
    "InvalidInput": InputError,
    "UnknownOption": InputError,
    "TooFewPoints": UndeterminedError,
    "DatumDefect": UndeterminedError,
    "SingularNormalMatrix": UndeterminedError,
    "Internal": InternalError,
}


def from_core(kind: str, message: str, details: dict) -> MetronetError:
    """Build the exception for a core error variant (called by `_core`)."""
    cls = CORE_KINDS.get(kind)
    if cls is None:
        return InternalError(f"unmapped core error {kind}: {message}")
    if "problems" in details:
        problems = [Problem(reason, table=field, index=index) for field, index, reason in details["problems"]]
        return InputError("invalid input", problems)
    if "free_motions" in details:
        return UndeterminedError(message, details["free_motions"])
    return cls(message)
