"""Write a `millipcd study` run's tables into docs/study.md (between the ``<!-- study-tables -->`` markers) from
the study's output files, keep what they were made of as docs/study_results.json, and copy the study's A-test and
B galleries to docs/study_gallery_A.png and docs/study_gallery_B.png, so that the doc says what the run measured
(tests/test_study_doc.py checks the doc's block is the record's).

    .venv/bin/python scripts/study_tables.py [runs/study]
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

from millipcd.workflows.study import StudyConfig, study_record, study_tables

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- study-tables -->", "<!-- /study-tables -->"


def study_block(record: dict) -> str:
    """The doc's block: the markers around :func:`millipcd.workflows.study.study_tables` of ``record``."""
    return f"{START}\n{study_tables(record)}{END}"


def config_of(steps: dict) -> StudyConfig:
    """The StudyConfig a study ran with, from its steps.json (JSON lists back to the config's tuples)."""
    raw = steps["_config"]
    return StudyConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()})


def main():
    out = Path(sys.argv[1] if len(sys.argv) > 1 else ROOT / "runs" / "study")
    steps_path = out / "steps.json"
    if not steps_path.exists():
        raise SystemExit(f"{steps_path}: no such file (run `millipcd study -o {out}` first)")
    steps = json.loads(steps_path.read_text())
    record = study_record(out, config_of(steps), steps, steps.get("_command", ""))
    (ROOT / "docs" / "study_results.json").write_text(json.dumps(record, indent=1) + "\n")
    doc_path = ROOT / "docs" / "study.md"
    doc = doc_path.read_text()
    if START not in doc or END not in doc:
        raise SystemExit(f"{doc_path}: no {START} ... {END} block")
    doc_path.write_text(re.sub(re.escape(START) + r".*?" + re.escape(END), lambda _: study_block(record), doc,
                               flags=re.S))
    for key in ("A", "B"):
        gallery = out / f"eval_{key}" / "gallery.png"
        if gallery.exists():
            shutil.copyfile(gallery, ROOT / "docs" / f"study_gallery_{key}.png")
    print(f"{doc_path}: study tables from {out}")


if __name__ == "__main__":
    main()
