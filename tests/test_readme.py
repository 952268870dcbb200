"""The README says what the code does: its Python example runs, and its demo figures are what the recorded
demo run (docs/demo_metrics.json, written with the README's block by scripts/readme_figures.py) measured
with the demo's current defaults."""

import inspect
import json
import re
from pathlib import Path

import pytest

from millipcd.workflows.demo import run_demo, summary_text
from tests.conftest import load_script

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _readme_figures():
    return load_script("scripts/readme_figures.py")


def test_readme_demo_figures_are_the_recorded_demo_run():
    mod = _readme_figures()
    metrics = json.loads((ROOT / "docs" / "demo_metrics.json").read_text())
    # the recorded run is one of `make demo` as it stands: its default room and length, 50 frames/s
    defaults = inspect.signature(run_demo).parameters
    assert metrics["room"] == defaults["room"].default and metrics["seconds"] == defaults["seconds"].default
    assert metrics["frames"] == round(50 * metrics["seconds"])
    for cloud in ("coarse", "coarse_ungated", "dense"):    # the record is a measurement, not edited by hand
        v = metrics[cloud]
        for d in ("0.1", "0.2", "0.3"):
            p, r, f = v[f"precision_{d}"], v[f"recall_{d}"], v[f"f_{d}"]
            assert f == pytest.approx(2 * p * r / (p + r), abs=2e-4), (cloud, d)
        assert v["precision_0.1"] <= v["precision_0.2"] <= v["precision_0.3"]
    # the README holds the block the demo prints of exactly those metrics, once
    block = mod.demo_block(metrics)
    assert summary_text(metrics) in block and README.count(mod.START) == 1 and block in README


@pytest.mark.slow
def test_readme_python_example_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"^```python\n(.*?)^```", README, flags=re.S | re.M)
    assert len(blocks) == 1, "the README has one Python example"
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "README.md", "exec"), {"__name__": "readme"})
    printed = capsys.readouterr().out
    m = re.search(r"(\d+) coarse, (\d+) dense points; F@0\.2 coarse ([\d.]+), dense ([\d.]+)", printed)
    assert m, printed
    coarse, dense, f_coarse, f_dense = int(m[1]), int(m[2]), float(m[3]), float(m[4])
    assert 0 < coarse < dense and 0 < f_coarse < f_dense      # the network adds points, and they help
    assert (tmp_path / "out" / "py" / "scan.capture.h5").is_file()
