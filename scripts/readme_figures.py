"""Write the demo's figures into README.md (between the ``<!-- demo-figures -->`` markers) from a demo run's
metrics.json, and keep a copy as docs/demo_metrics.json, so that the README says what `make demo` printed
(tests/test_readme.py checks the two agree).

    .venv/bin/python scripts/readme_figures.py [out/demo/metrics.json]
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from millipcd.workflows.demo import summary_text

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- demo-figures -->", "<!-- /demo-figures -->"


def demo_block(metrics: dict) -> str:
    return f"{START}\n```\n{summary_text(metrics)}\n```\n{END}"


def main():
    src = Path(sys.argv[1] if len(sys.argv) > 1 else ROOT / "out" / "demo" / "metrics.json")
    metrics = json.loads(src.read_text())
    keep = {k: metrics[k] for k in ("room", "frames", "seconds", "coarse", "coarse_ungated", "dense",
                                    "ground_truth_points", "ground_truth_max_range_m", "coarse_gate_m")}
    (ROOT / "docs" / "demo_metrics.json").write_text(json.dumps(keep, indent=1) + "\n")
    readme = (ROOT / "README.md").read_text()
    if START not in readme:
        raise SystemExit(f"{ROOT / 'README.md'}: no {START} ... {END} block")
    new = re.sub(re.escape(START) + r".*?" + re.escape(END), lambda _: demo_block(keep), readme, flags=re.S)
    (ROOT / "README.md").write_text(new)
    print(f"README.md: demo figures from {src}")


if __name__ == "__main__":
    main()
