import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

import scenes
from millipcd.testing.rooms import write_room_folder
from scenes.materials import (ITU_ABCD, MATERIALS, ROUGHNESS_M, ROUGHNESS_SCALE, Material, monostatic_pattern,
                              permittivity, rayleigh_factor, scattering_from_roughness)


def test_scattering_coefficient_from_roughness_known_values():
    """S^2 = 1 - exp(-(4 pi sigma / lambda)^2): 0.15 mm at 61.5 GHz (lambda 4.875 mm) gives
    4 pi sigma / lambda = 0.3867, rho^2 = exp(-0.1495) = 0.8611, S = 0.3727 (worked by hand)."""
    assert scattering_from_roughness(0.15e-3, 61.5e9) == pytest.approx(0.3727, abs=2e-4)
    assert scattering_from_roughness(0.0) == 0.0
    assert rayleigh_factor(0.15e-3, 61.5e9, cos_theta=0.5) == pytest.approx(np.exp(-0.1495 / 4), rel=1e-3)
    # every preset's S is the mapping of its (scaled) rms height, and is what Sionna gets at that frequency
    for name, m in MATERIALS.items():
        assert m.roughness_m == pytest.approx(ROUGHNESS_M[name] * ROUGHNESS_SCALE), name
        assert m.scattering_coefficient == pytest.approx(scattering_from_roughness(m.roughness_m), abs=1e-6), name
        assert m.scattering_at(60e9) < m.scattering_at(64e9) or m.roughness_m == 0, name


def test_old_room_json_still_loads(tmp_path):
    """A material of a room.json written before roughness and patterns were stored keeps its own S."""
    old = {"itu": "plasterboard", "thickness_m": 0.0125, "scattering_coefficient": 0.3, "color": [1, 1, 1],
           "description": "old"}
    m = Material.from_json(old)
    assert m.roughness_m is None and m.pattern == "lambertian"
    assert m.scattering_at(60e9) == m.scattering_at(64e9) == 0.3
    room = scenes.load(write_room_folder(tmp_path / "old", {"walls": (trimesh.creation.box((1, 1, 1)), old)}))
    assert room.materials["walls"] == m
    # and what is written now reads back unchanged
    for name, preset in MATERIALS.items():
        assert Material.from_json(json.loads(json.dumps(preset.to_json()))) == preset, name


@pytest.mark.parametrize("bad", [{"roughness_m": -1e-4}, {"pattern": "mirror"}, {"alpha_r": 0},
                                 {"pattern": "backscattering", "lambda_": 1.5}])
def test_invalid_scattering_parameters_are_rejected(bad):
    with pytest.raises(ValueError, match="plasterboard"):
        Material("plasterboard", 0.0125, 0.3, (1, 1, 1), **bad)


@pytest.mark.parametrize("pattern,kw", [("lambertian", {}), ("directive", {"alpha_r": 4}),
                                        ("backscattering", {"alpha_r": 3, "alpha_i": 5, "lambda_": 0.4})])
def test_monostatic_pattern_equals_sionnas(pattern, kw):
    """The numpy pattern back towards the source is Sionna RT's own scattering pattern at k_o = -k_i."""
    pytest.importorskip("mitsuba")
    import sim  # noqa: F401  (sets DRJIT_LIBLLVM_PATH before mitsuba is imported)
    import mitsuba as mi
    from sionna.rt.radio_materials.scattering_pattern import scattering_pattern_registry

    c = np.array([1.0, 0.9, 0.7, 0.3])
    s = np.sqrt(1 - c * c)
    ki, ko = mi.Vector3f(s, 0 * s, -c), mi.Vector3f(-s, 0 * s, c)
    theirs = np.asarray(scattering_pattern_registry.get(pattern)(**kw)(ki, ko))
    ours = monostatic_pattern(c, pattern, kw.get("alpha_r", 1), kw.get("alpha_i", 1), kw.get("lambda_", 1.0))
    np.testing.assert_allclose(ours, theirs, rtol=1e-5)
    if pattern == "lambertian":
        np.testing.assert_allclose(ours, c / np.pi, rtol=1e-12)


def test_brick_is_rejected_because_it_is_undefined_at_60_ghz():
    with pytest.raises(ValueError, match="brick"):
        Material("brick", 0.1, 0.3, (1, 0, 0))


def test_permittivity_known_values_at_60_ghz():
    # P.2040 Table 3: plasterboard eps = 2.73, sigma = 0.0085 * 60^0.9395 = 0.398 S/m; metal sigma = 1e7 S/m
    eps, sigma = permittivity("plasterboard", 60e9)
    assert eps == pytest.approx(2.73)
    assert sigma == pytest.approx(0.0085 * np.exp(0.9395 * np.log(60.0)), rel=1e-12)
    assert sigma == pytest.approx(0.398, abs=1e-3)
    assert permittivity("metal", 60e9)[1] == pytest.approx(1e7)


def test_abcd_table_matches_sionna_source():
    """The coefficients copied here are the ones Sionna RT uses (read from its source, not imported)."""
    spec = importlib.util.find_spec("sionna")
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("sionna not installed")
    src = Path(list(spec.submodule_search_locations)[0]) / "rt" / "radio_materials" / "itu.py"
    if not src.is_file():
        pytest.skip(f"{src} not found")
    text = src.read_text()
    for name, abcd in ITU_ABCD.items():
        block = re.search(rf'"{name}"\s*:\s*\{{(.*?)\}}', text, re.S).group(1)
        ranges = re.findall(r"\(\s*([\d.]+)\s*,\s*([\d.]+)\s*\)\s*:\s*\(([^)]*)\)", block)
        hits = [tuple(float(v) for v in vals.split(",")) for lo, hi, vals in ranges if float(lo) <= 60 <= float(hi)]
        assert hits == [abcd], name
