import warnings
from pathlib import Path

import pytest

from tests.ci import pytest_make_collect_report, pytest_runtest_makereport  # noqa: F401 (hooks: CI fails on a skip)

# torch's sparse-CSR beta warning is noise for us; everything else stays visible.
warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta state")
warnings.filterwarnings("ignore", message="Sparse invariant checks are implicitly disabled")

REPO = Path(__file__).resolve().parents[1]
REAL_CAPTURES = REPO.parent / "shared" / "testdata" / "real_captures"
GRID_DIR = REAL_CAPTURES / "iwr6843isk_sar_grid_zhuoming34"


@pytest.fixture(scope="session")
def real_captures() -> Path:
    if not REAL_CAPTURES.is_dir():
        pytest.skip(f"real captures not found at {REAL_CAPTURES} (shared/ must sit next to the checkout)")
    return REAL_CAPTURES


@pytest.fixture(scope="session")
def grid_dir() -> Path:
    """The real grid-scan recording (hw import-grid); a skip when missing, a failure under CI (tests/ci.py)."""
    if not (GRID_DIR / "sardata").is_dir():
        pytest.skip(f"real capture {GRID_DIR} is missing (expected ../shared/testdata/real_captures next to the checkout)")
    return GRID_DIR
