"""Shared fixtures: the real captures in ../shared/testdata/real_captures (read-only, never copied)."""

import os
from pathlib import Path

import pytest

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "testdata" / "real_captures"
DCA_DIR = REAL / "iwr6843isk_dca1000_mmwave_eyes"
UART_DIR = REAL / "iwr6843isk_uart_syncloss_juhasch"


def _need(d: Path) -> Path:
    if not d.is_dir():
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):   # CI must run them (DESIGN.md)
            pytest.fail(f"real capture {d} is missing (CI=true: it must be present)")
        pytest.skip(f"real capture {d} is missing (expected ../shared/testdata/real_captures next to the checkout)")
    return d


@pytest.fixture(scope="session")
def dca_dir() -> Path:
    return _need(DCA_DIR)


@pytest.fixture(scope="session")
def uart_dir() -> Path:
    return _need(UART_DIR)
