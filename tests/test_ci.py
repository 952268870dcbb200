"""Under CI=true a skip fails the run (tests/ci.py); outside CI it stays a skip."""

import os
import subprocess
import sys
import textwrap

from tests.conftest import REPO

_TESTS = textwrap.dedent("""
    import pytest

    def test_missing_dependency():
        pytest.importorskip("no_such_module_millipcd")

    @pytest.mark.skipif(True, reason="chromium not on PATH")
    def test_marked():
        pass

    @pytest.mark.skipif(True, reason="not applicable: glibc only")
    def test_platform():
        pass

    @pytest.mark.xfail(reason="known")
    def test_xfail():
        assert False

    def test_passes():
        pass
""")


def _run(tmp_path, ci: str | None):
    (tmp_path / "conftest.py").write_text("from tests.ci import pytest_make_collect_report, pytest_runtest_makereport\n")
    (tmp_path / "test_sample.py").write_text(_TESTS)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    if ci is not None:
        env["CI"] = ci
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider", "--rootdir",
                           str(tmp_path), str(tmp_path)], capture_output=True, text=True, env=env, cwd=tmp_path)


def test_outside_ci_a_missing_dependency_skips(tmp_path):
    proc = _run(tmp_path, None)
    assert proc.returncode == 0, proc.stdout
    assert "1 passed, 3 skipped, 1 xfailed" in proc.stdout


def test_under_ci_a_missing_dependency_fails_the_run(tmp_path):
    proc = _run(tmp_path, "true")
    assert proc.returncode == 1, proc.stdout
    # the skip in the test body fails it; the skipif mark (setup phase) reports as an error
    assert "1 failed, 1 passed, 1 skipped, 1 xfailed, 1 error" in proc.stdout
    assert "CI=true: a skip fails the run here" in proc.stdout and "no_such_module_millipcd" in proc.stdout
    assert "chromium not on PATH" in proc.stdout
