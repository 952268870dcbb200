"""The clutter generator: deterministic per seed, inside the room, on its supports, in the ground truth."""

import numpy as np
import pytest

import scenes
from scenes import clutter as C
from scenes import furniture as F
from scenes.geometry import points_in_polygon

SEEDS = [(16, "A"), (27, "A"), (28, "B")]   # small rooms (13-17 m²) with 7-17 clutter objects each


def clutter_of(room):
    return [o for o in room.objects if "_clutter_" in o.name]


@pytest.fixture(scope="module")
def rooms():
    return {key: scenes.generate(*key) for key in SEEDS}


def test_same_seed_same_clutter_and_density_scales_the_count(rooms):
    for key, r in rooms.items():
        again = scenes.generate(*key)
        assert [o.to_json() for o in clutter_of(again)] == [o.to_json() for o in clutter_of(r)]
        bare = scenes.generate(*key, clutter=0.0)
        assert clutter_of(bare) == []
        # the furniture does not depend on the clutter density (its own random stream)
        assert [o.to_json() for o in bare.objects] == [o.to_json() for o in r.objects if "_clutter_" not in o.name]
    n1 = sum(len(clutter_of(r)) for r in rooms.values())
    n3 = sum(len(clutter_of(scenes.generate(*key, clutter=3.0))) for key in SEEDS)
    assert n1 >= 20 and n3 > 1.8 * n1
    with pytest.raises(ValueError, match="clutter"):
        scenes.generate(1, "A", clutter=-1.0)


def test_clutter_lies_inside_the_room_on_a_support(rooms):
    for key, r in rooms.items():
        tops = [max(o.parts, key=lambda p: p.size[0] * p.size[1]) for o in r.objects if o.kind in ("desk", "table")]
        heights = {0.0} | {round(p.center[2] + p.size[2] / 2, 6) for p in tops}
        for o in clutter_of(r):
            lo, hi = o.bounds()
            assert o.kind in C.CLUTTER_KINDS
            assert points_in_polygon(np.array([lo[:2], hi[:2], [lo[0], hi[1]], [hi[0], lo[1]]]), r.floor_polygon).all()
            assert hi[2] < r.height
            # its lowest point stands on the floor or on a desk/table top (to 1 mm)
            assert min(abs(lo[2] - h) for h in heights) < 1e-3, (key, o.name, lo[2])


def test_every_clutter_object_is_in_the_ground_truth(rooms):
    r = rooms[(27, "A")]
    pts, _ = r.ground_truth
    for o in clutter_of(r):
        lo, hi = o.bounds()
        near = np.all((pts >= lo - 0.01) & (pts <= hi + 0.01), axis=1)
        area = sum(2 * (p.size[0] * p.size[1] + p.size[1] * p.size[2] + p.size[0] * p.size[2]) for p in o.parts)
        # at least a tenth of the points its surface would hold at 2 cm spacing (the rest: underside, contacts)
        assert near.sum() >= max(3, 0.1 * area / r.gt_spacing ** 2), (o.name, near.sum())


def test_a_book_on_a_shelf_is_in_the_ground_truth():
    from tests.scenes.test_room import empty_room

    shelf = F.bookshelf("shelf", 2.0, 0.185, 0.0, rng=np.random.default_rng(0), fill=1.0)
    books = [p for p in shelf.parts if p.size[0] < 0.08 and p.size[2] > 0.1]
    assert len(books) >= 20
    r = empty_room(objects=[shelf])
    pts, nrm = r.ground_truth
    for b in books[:10]:
        # the spine (front face, +y) is sampled
        front = np.abs(pts[:, 1] - (b.center[1] + b.size[1] / 2)) < 1e-4
        inside = np.all(np.abs(pts[:, [0, 2]] - np.array(b.center)[[0, 2]]) <= np.array(b.size)[[0, 2]] / 2, axis=1)
        assert np.count_nonzero(front & inside & (nrm[:, 1] > 0.99)) >= 1


def test_every_object_of_the_grid_office_is_in_the_ground_truth():
    r = scenes.builtin("grid_scan_office")
    pts, _ = r.ground_truth
    assert len(r.objects) >= 15 and {"office_chair", "desk", "monitor", "box", "container", "cable", "tv"} <= {
        o.kind for o in r.objects}
    for o in r.objects:
        lo, hi = o.bounds()
        assert np.count_nonzero(np.all((pts >= lo - 0.01) & (pts <= hi + 0.01), axis=1)) >= 20, o.name
    chair = next(o for o in r.objects if o.name == "chair")
    assert not any(p.material == "metal" and p.size[0] * p.size[2] > 0.01 for p in chair.parts)   # no flat metal face


def test_expected_counts_and_density_fit_on_the_grid_office():
    """The grid office's desks (1.3 x 0.75 and 1.2 x 0.6 m tops) and 15.8 m of wall give 5.085 + 3.95 + 1.2
    expected objects at density 1; the 9 the camera shows fit 0.879 +- 0.293, and the default lies within
    one standard error of that."""
    from scenes import clutter, grid_office

    room = grid_office.grid_scan_office()
    furniture = [o for o in room.objects if o.kind not in clutter.CLUTTER_KINDS]
    e = clutter.expected_counts(furniture, room.floor_polygon, density=2.0)
    assert e == pytest.approx({"top": 2 * 3.0 * (1.3 * 0.75 + 1.2 * 0.6), "floor": 2 * 0.25 * 15.8, "cable": 2 * 1.2})
    d, err = grid_office.clutter_fit()
    assert d == pytest.approx(9 / 10.235, abs=1e-3) and err == pytest.approx(3 / 10.235, abs=1e-3)
    assert abs(clutter.CLUTTER_DEFAULT - d) <= err
    with pytest.raises(ValueError, match="sum to zero"):
        clutter.fit_density({"top": 1}, {"top": 0.0})
