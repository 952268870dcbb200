"""benchmarks/grid_points.py and grid_variants.py: one set of variant tokens for the grid office."""

import pytest

from tests.conftest import load_script


@pytest.fixture(scope="module")
def points():
    return load_script("benchmarks/grid_points.py")


@pytest.fixture(scope="module")
def variants():
    return load_script("benchmarks/grid_variants.py")


def test_scene_tokens_change_the_office_and_nothing_else(points):
    import scenes

    office = scenes.builtin("grid_scan_office")
    n_metal = sum(p.material == "metal" for o in office.objects if o.name == "chair" for p in o.parts)
    assert n_metal > 0
    no_metal = points.variant_room({"no_chair_metal"})
    chair = next(o for o in no_metal.objects if o.name == "chair")
    assert chair.parts and all(p.material != "metal" for p in chair.parts)
    assert [o.name for o in no_metal.objects] == [o.name for o in office.objects]
    assert "chair" not in [o.name for o in points.variant_room({"no_chair"}).objects]
    smooth = points.variant_room({"floor_sigma_0.06"})
    floor = next(p.material for p in smooth.parts if str(p.object).startswith("floor"))
    assert smooth.materials[floor].roughness_m == pytest.approx(0.06e-3)
    assert office.materials[floor].roughness_m != pytest.approx(0.06e-3)      # the built-in is not changed
    assert sum(p.material == "metal" for o in scenes.builtin("grid_scan_office").objects if o.name == "chair"
               for p in o.parts) == n_metal


def test_grid_variants_are_sets_of_grid_points_tokens(variants, points):
    assert variants.tokens("base") == "sionna"
    assert variants.tokens("fixed") == "base"                 # simulate_grid's path set
    assert variants.tokens("depth_4") == "sionna+depth_4+no_floor"
    assert variants.tokens("no_chair") == "sionna+no_chair"
    for v in variants.DEFAULT.split(","):
        assert set(variants.tokens(v).split("+")) <= points.VARIANT_TOKENS | {"depth_4"}
    with pytest.raises(ValueError, match="rms heights"):
        variants.tokens("scatter_x2")
    with pytest.raises(ValueError, match="unknown variant"):
        variants.tokens("no_such")


def test_an_unknown_token_is_refused_before_any_tracing(points):
    with pytest.raises(ValueError, match="unknown variant token 'nope'"):
        points.simulate(None, None, "sionna+nope", 10, 16)
