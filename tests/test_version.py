"""One version number: pyproject.toml's, which the installed metadata, ``millipcd.__version__`` and
``millipcd --version`` all show."""

import tomllib
from pathlib import Path

import pytest

import millipcd
from millipcd.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


def test_version_is_pyprojects_everywhere(capsys):
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert millipcd.__version__ == declared, (
        f"installed metadata says {millipcd.__version__}, pyproject.toml {declared}: re-run scripts/setup.sh")
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.strip() == f"millipcd {declared}"
