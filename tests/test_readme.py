"""The README's demo figures are the ones docs/demo_metrics.json records (scripts/readme_figures.py writes both
from a demo run), in the words the demo prints."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_readme_demo_figures_match_the_recorded_demo_metrics():
    spec = importlib.util.spec_from_file_location("readme_figures", ROOT / "scripts" / "readme_figures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    metrics = json.loads((ROOT / "docs" / "demo_metrics.json").read_text())
    readme = (ROOT / "README.md").read_text()
    assert readme.count(mod.START) == 1 and mod.demo_block(metrics) in readme
