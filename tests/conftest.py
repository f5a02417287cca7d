from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
REFERENCE = REPO / "tests" / "reference"


@pytest.fixture
def repo() -> Path:
    return REPO
