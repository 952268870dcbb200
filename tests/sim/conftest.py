"""Tiny scene folders built with trimesh in the scene-folder contract (docs/CONTRACTS.md)."""

import pytest
import trimesh

from millipcd.testing.rooms import METAL, box_room_groups, plate_mesh, write_room_folder


@pytest.fixture(scope="session")
def plate_room(tmp_path_factory):
    """Factory: plate_room(distance, yaw_deg, material) -> folder with one plate."""
    base = tmp_path_factory.mktemp("plates")

    def make(distance=2.0, yaw_deg=0.0, material=METAL):
        d = base / f"plate_{distance}_{yaw_deg}_{material['itu']}_{material['scattering_coefficient']}"
        if not d.exists():
            write_room_folder(d, {"plate": (plate_mesh(distance, yaw_deg), material)})
        return d
    return make


@pytest.fixture(scope="session")
def box_room(tmp_path_factory):
    d = tmp_path_factory.mktemp("box") / "box_room"
    groups = box_room_groups()
    shell = groups["walls"][0]
    pts, _ = trimesh.sample.sample_surface_even(shell, 4000, seed=0)
    return write_room_folder(d, groups, name="box", ground_truth=pts)
