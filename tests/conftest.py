import importlib.util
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


def load_script(relative_path: str):
    """A script of the repository (e.g. ``benchmarks/emd_density.py``) imported as a module, for tests that
    call its functions or its ``main`` in this process."""
    path = REPO / relative_path
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pytest_collection_modifyitems(config, items):
    """The order pytest-xdist hands modules out in (pyproject: ``--dist loadfile --no-loadscope-reorder``,
    one module per worker at a time, so a module-scoped fixture is built once): modules with a ``slow`` test
    first, then by number of tests, so that no long module is left for last and the two workers finish
    together. Within a module the order is pytest's."""
    modules: dict = {}
    for item in items:
        modules.setdefault(item.nodeid.split("::")[0], []).append(item)
    rank = {m: (not any(i.get_closest_marker("slow") for i in its), -len(its)) for m, its in modules.items()}
    items[:] = [i for m in sorted(modules, key=lambda m: rank[m]) for i in modules[m]]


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
