"""The metronet error hierarchy. Every error a user can cause is a
`MetronetError`; its `exit_code` is what the command line returns (2 bad
input, 3 the data cannot determine the answer, 4 an optional extra is not
installed). Each kind of core error has its own class carrying its fields
(`from_core` builds them); the two public families are `InputError` and
`UndeterminedError`."""
# Layer rule: imports nothing of metronet (the binding imports this module).

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Optional, Sequence


@dataclass(frozen=True)
class Problem:
    """One located problem in an input: file, table (sheet), row, column."""

    message: str
    file: Optional[str] = None
    table: Optional[str] = None
    row: Optional[int] = None
    column: Optional[str] = None
    #: zero-based index of the row (point) in the tables or arrays given to the core
    index: Optional[int] = None
    #: "row" in a spreadsheet, "record" in a JSON list, "line" in a text file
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
        if self.index is not None and self.row is None:
            where.append(f"point {self.index}")
        return f"{', '.join(where)}: {self.message}" if where else self.message


class MetronetError(Exception):
    """Base of every metronet error."""

    exit_code = 1


class InputError(MetronetError, ValueError):
    """Bad input: every problem found, each located (a ValueError, as Python
    calls a bad value)."""

    exit_code = 2

    def __init__(self, message: str, problems: Sequence[Problem] = ()):
        self.message = message
        self.problems = list(problems)
        lines = [message] + [f"  - {p}" for p in self.problems]
        super().__init__("\n".join(lines))

    def relocated(self, locate: Callable[[Problem], Problem], message: Optional[str] = None) -> InputError:
        """The same error with every problem passed through `locate` (from
        the core's table and row index to the file's sheet and row)."""
        return InputError(message or self.message, [locate(p) for p in self.problems])


class ShapeError(InputError):
    """Arrays whose shapes do not match (`what`: `expected`, `got`)."""

    def __init__(self, message: str, what: str = "", expected: int = 0, got: int = 0):
        super().__init__(message)
        self.what, self.expected, self.got = what, expected, got


class UnknownOptionError(InputError):
    """An option value the core does not know (`option`, `value`, `expected`)."""

    def __init__(self, message: str, option: str = "", value: str = "", expected: Sequence[str] = ()):
        super().__init__(message)
        self.option, self.value, self.expected = option, value, list(expected)


class ConflictingOptionsError(InputError):
    """Options that cannot be used together (`options`, `reason`)."""

    def __init__(self, message: str, options: Sequence[str] = (), reason: str = ""):
        super().__init__(message)
        self.options, self.reason = list(options), reason


class UndeterminedError(MetronetError):
    """The data cannot determine the answer: too few points, a datum defect,
    a singular normal matrix, no convergence."""

    exit_code = 3


class DatumDefectError(UndeterminedError):
    """The geometry leaves motions free; `free_motions` names them."""

    def __init__(self, message: str, free_motions: Sequence[str] = ()):
        super().__init__(message)
        self.free_motions = list(free_motions)


class RankDeficiencyError(UndeterminedError):
    """The normal matrix is singular: `rank` of `n`."""

    def __init__(self, message: str, rank: int = 0, n: int = 0):
        super().__init__(message)
        self.rank, self.n = rank, n


class TooFewPointsError(UndeterminedError):
    """The `model` needs `needed` points, `given` were given."""

    def __init__(self, message: str, model: str = "", needed: int = 0, given: int = 0):
        super().__init__(message)
        self.model, self.needed, self.given = model, needed, given


class ConvergenceError(UndeterminedError):
    """The solver stopped without a usable solution; `report` is its report
    (termination, iterations, message, brief, cost_history)."""

    def __init__(self, message: str, report: Optional[dict] = None):
        super().__init__(message)
        self.report = dict(report or {})


class MissingExtraError(MetronetError):
    """An optional part of metronet (an extra) is not installed."""

    exit_code = 4


#: What an extra needs beyond pip, said when it is missing.
EXTRA_NOTES = {"cad": " (on Debian or Ubuntu cadquery also needs the system libraries libgl1 and libx11-6)"}


def require_extra(module: str, purpose: str, extra: str = "cad"):
    """Import `module` of `extra`, or raise MissingExtraError saying how to
    install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise MissingExtraError(f"{purpose} needs {module} ({e}); install it with: pip install metronet[{extra}]"
                                f"{EXTRA_NOTES.get(extra, '')}") from None


class InternalError(MetronetError):
    """A defect in metronet itself; please report it."""

    exit_code = 1


#: The class each core error variant maps to (tested to be complete).
CORE_KINDS = {
    "ShapeMismatch": ShapeError,
    "InvalidInput": InputError,
    "UnknownOption": UnknownOptionError,
    "ConflictingOptions": ConflictingOptionsError,
    "TooFewPoints": TooFewPointsError,
    "DatumDefect": DatumDefectError,
    "SingularNormalMatrix": RankDeficiencyError,
    "Internal": InternalError,
}


def from_core(kind: str, message: str, details: dict) -> MetronetError:
    """Build the exception for a core error variant with its fields (called
    by `_core`)."""
    cls = CORE_KINDS.get(kind)
    if cls is None:
        return InternalError(f"unmapped core error {kind}: {message}")
    if cls is InputError:
        problems = [Problem(reason, table=table, index=row, column=column)
                    for table, row, column, reason in details.get("problems", [])]
        return InputError("invalid input", problems)
    return cls(message, **details)


def located(problem: Problem, **where) -> Problem:
    """`problem` with the location fields `where` set."""
    return replace(problem, **where)
