"""scripts/setup.sh (the README's two commands run it): a disk too full for the install stops it at once."""

import os
import shutil
import subprocess

from tests.conftest import REPO


def test_setup_on_a_full_disk_stops_with_one_line_naming_the_folder(tmp_path):
    (tmp_path / "scripts").mkdir()
    shutil.copy(REPO / "scripts" / "setup.sh", tmp_path / "scripts" / "setup.sh")
    (tmp_path / "pyproject.toml").write_text("[project]\nname = 'x'\n")
    venv_bin = tmp_path / ".venv" / "bin"
    venv_bin.mkdir(parents=True)
    fake = tmp_path / "fakebin"
    fake.mkdir()
    for path, body in ((venv_bin / "python", "exit 0"),       # a venv already made, nothing installed yet
                       (fake / "df", "echo 'Filesystem 1024-blocks Used Available Capacity Mounted on'\n"
                                     "echo '/dev/vda 264000000 261900000 2100000 99% /'")):   # 2.0 GiB free
        path.write_text("#!/bin/sh\n" + body + "\n")
        path.chmod(0o755)
    env = dict(os.environ, PATH=f"{fake}{os.pathsep}{os.environ['PATH']}")
    proc = subprocess.run(["bash", "scripts/setup.sh"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(tmp_path) in lines[0], proc.stderr
    assert "2050 MB free, the install needs about 5 GB" in lines[0]
    assert not (tmp_path / ".venv" / ".millipcd-installed").exists()
