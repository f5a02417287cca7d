from collections import Counter
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
REFERENCE = REPO / "tests" / "reference"


@pytest.fixture
def repo() -> Path:
    return REPO


#: The mutation-fuzz cases run, by class (tests/test_fuzz.py adds to it).
FUZZ_CASES: Counter = Counter()


def pytest_terminal_summary(terminalreporter):
    if not FUZZ_CASES:
        return
    terminalreporter.section("mutation fuzzing: cases run per class (every one passed its oracles)"
                             if not terminalreporter.stats.get("failed") else "mutation fuzzing: cases run per class")
    families: Counter = Counter()
    for name, n in sorted(FUZZ_CASES.items()):
        terminalreporter.write_line(f"{n:6d}  {name}")
        families[name.split(" (")[0]] += n
    terminalreporter.write_line("")
    for name, n in sorted(families.items()):
        terminalreporter.write_line(f"{n:6d}  {name}, in all")
    terminalreporter.write_line(f"{sum(FUZZ_CASES.values()):6d}  cases")
