"""Under ``CI=true`` a skipped test fails the run: CI has every dependency and ``../shared/testdata``.

Outside CI a missing optional piece (embreex, mitsuba, chromium, ray, the real recordings next to the
checkout) still skips, with the reason. A test that cannot apply on a platform at all (glibc's malloc on
macOS) says so with a reason starting ``not applicable:``; only those skip under CI too. ``xfail`` is
left alone. The hooks are re-exported by ``tests/conftest.py``.
"""

from __future__ import annotations

import os

import pytest

NOT_APPLICABLE = "not applicable:"


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def _reason(longrepr) -> str:
    if isinstance(longrepr, tuple) and len(longrepr) == 3:      # (path, line, "Skipped: reason")
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


def _fail_if_ci(report) -> None:
    if not (in_ci() and report.skipped) or hasattr(report, "wasxfail"):
        return
    reason = _reason(report.longrepr)
    if reason.startswith(NOT_APPLICABLE):
        return
    report.outcome = "failed"
    report.longrepr = f"CI=true: a skip fails the run here (install what is missing): {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _fail_if_ci(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    _fail_if_ci(outcome.get_result())
