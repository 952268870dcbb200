"""Tiny scene folders built with trimesh in the scene-folder contract (docs/CONTRACTS.md)."""

import numpy as np
import pytest
import trimesh

from millipcd.testing.rooms import write_room_folder

METAL = {"itu": "metal", "thickness_m": 0.01, "scattering_coefficient": 0.0}
PLASTER = {"itu": "plasterboard", "thickness_m": 0.0125, "scattering_coefficient": 0.3}


def plate_mesh(distance, yaw_deg=0.0, width=2.0, height=1.0, z=0.0):
    """A 2 cm thick plate whose front face is ``distance`` m along +x, turned by ``yaw_deg`` about z at
    its face centre (so the specular point moves off-centre as the plate turns)."""
    plate = trimesh.creation.box(extents=(0.02, width, height))
    plate.apply_translation((distance + 0.01, 0, z))
    rot = trimesh.transformations.rotation_matrix(np.radians(yaw_deg), [0, 0, 1], point=(distance, 0, z))
    plate.apply_transform(rot)
    return plate


def box_room_groups(size=(5.0, 4.0, 2.7), cabinet=True):
    """Walls/floor/ceiling of a closed box (inward faces) centred at the origin on the floor, plus an
    optional metal cabinet in one corner."""
    shell = trimesh.creation.box(extents=size)
    shell.apply_translation((0, 0, size[2] / 2))
    shell.invert()
    groups = {"walls": (shell, PLASTER)}
    if cabinet:
        cab = trimesh.creation.box(extents=(0.5, 1.0, 1.8))
        cab.apply_translation((size[0] / 2 - 0.5, size[1] / 2 - 0.8, 0.9))
        groups["cabinet"] = (cab, {**METAL, "scattering_coefficient": 0.1})
    return groups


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
