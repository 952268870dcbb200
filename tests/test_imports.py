"""The design's import rules (docs/ARCHITECTURE.md): import-linter contracts from pyproject.toml, no import circles,
and light modules that really import light (in a fresh interpreter, so nothing loaded earlier hides it)."""

import json
import subprocess
import sys

import pytest

from tests.conftest import REPO

PACKAGES = ("millipcd", "scenes", "sim", "hardware")


def test_import_linter_contracts_are_kept():
    cli = pytest.importorskip("importlinter.cli", reason="import-linter (the dev extra) checks the import rules")
    assert cli.lint_imports(config_filename=str(REPO / "pyproject.toml"), no_cache=True) == 0


def test_no_import_circles():
    grimp = pytest.importorskip("grimp", reason="grimp comes with import-linter (the dev extra)")
    graph = grimp.build_graph(*PACKAGES)
    circles = sorted({tuple(sorted((m, b))) for m in graph.modules for b in graph.find_modules_directly_imported_by(m)
                      if b in graph.modules and b != m and graph.find_shortest_chain(importer=b, imported=m)})
    assert circles == []


_PROBE = """
import json, sys
for name in sys.argv[1:]:
    __import__(name)
heavy = ("torch", "sionna", "mitsuba", "drjit", "trimesh", "scenes", "sim")
print(json.dumps(sorted(m for m in heavy if m in sys.modules)))
"""


@pytest.mark.parametrize("modules, allowed", [
    (["millipcd.radar", "millipcd.capture", "millipcd.rangefft", "millipcd.ply"], []),
    (["hardware", "hardware.ticfg", "hardware.dca1000", "hardware.dca1000_udp", "hardware.tlv", "hardware.iwr6843",
      "hardware.poses", "hardware.clocksync", "hardware.importer", "hardware.grid", "hardware.depthcam"], []),
    (["millipcd.cli.main"], []),                 # building the parser is light too: commands import lazily
    (["millipcd.model_config", "millipcd.train_config"], []),   # the CLI lists the configs' fields
    (["scenes"], ["scenes", "trimesh"]),         # scenes: trimesh and numpy only
])
def test_light_modules_import_no_torch_sionna_or_mitsuba(modules, allowed):
    out = subprocess.run([sys.executable, "-c", _PROBE, *modules], capture_output=True, text=True, check=True,
                         cwd=REPO)
    assert json.loads(out.stdout) == allowed
