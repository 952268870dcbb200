"""docs/study.md says what the recorded study run measured: its tables are the block scripts/study_tables.py
renders from docs/study_results.json (the study's results.json and steps.json), not typed by hand."""

import json
import re

from tests.conftest import REPO as ROOT
from tests.conftest import load_script


def _script():
    return load_script("scripts/study_tables.py")


def test_study_doc_tables_are_the_recorded_run():
    mod = _script()
    record = json.loads((ROOT / "docs" / "study_results.json").read_text())
    doc = (ROOT / "docs" / "study.md").read_text()
    assert doc.count(mod.START) == 1 and doc.count(mod.END) == 1
    assert mod.study_block(record) in doc
    # the record is a study of all four methods, on both buildings, Traditional range-gated
    for key in ("A", "B"):
        r = record["eval"][key]
        assert set(r["methods"]) >= {"traditional", "deeppoint", "millipcd", "millipcd_local"}
        assert r["traditional_gate_m"] == 5.0 and r["split"] == "test"
        assert all(0 <= m["f_0.2"]["median"] <= 1 for m in r["methods"].values())
    assert record["eval"]["A"]["patches"] == record["datasets"]["A"]["counts"]["test"]
    assert record["eval"]["B"]["patches"] == record["datasets"]["B"]["counts"]["test"]
    # the study's settings the doc states are the recorded ones: its room counts, or the given datasets'
    cfg = record["config"]
    for key, style in (("a", "A"), ("b", "B")):
        if cfg.get(f"data_{key}"):     # a given dataset: the rooms its description records
            rooms = re.search(rf"(\d+) style-{style} rooms", record["datasets"][style]["describe"]).group(1)
        else:
            rooms = cfg[f"rooms_{key}"]
        assert f"{rooms} style-{style} rooms" in doc
    for png in ("study_gallery_A.png", "study_gallery_B.png"):
        assert (ROOT / "docs" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
