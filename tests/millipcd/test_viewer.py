"""Pictures (render_clouds), the self-contained WebGL viewer page, and ``millipcd view``.

The browser tests load the page in headless Chromium (Debian package ``chromium``) and are skipped when it
is not on PATH (a failure under CI=true, tests/ci.py); they check that the page drew every embedded point, that pixels other than the background
reached the canvas and the screenshot, and that no script error happened -- and, as a control, that the
same check does catch a page whose script fails.
"""

from __future__ import annotations

import base64
import json
import re
import shutil

import numpy as np
import pytest
from matplotlib.image import imread

from millipcd.cli.main import main
from millipcd.ply import write_ply
from millipcd.testing.browser import browser_check
from millipcd.view import clouds_of_file
from millipcd.viewer import viewer_payload, write_viewer_html
from millipcd.viz import TRAJECTORY_COLOR, render_clouds, scene_bounds

needs_chromium = pytest.mark.skipif(shutil.which("chromium") is None,
                                    reason="chromium not on PATH (Debian: apt-get install -y chromium)")


def toy_room(n=3000, seed=0) -> np.ndarray:
    """float [5n + n/3, 3]: a 4 x 3 x 2.5 m room (floor, three walls) with a 1 x 0.6 m table at 0.75 m."""
    u = np.random.default_rng(seed).random((n, 2))
    return np.concatenate([np.c_[u[:, 0] * 4, u[:, 1] * 3, np.zeros(n)],
                           np.c_[u[:, 0] * 4, np.full(n, 3.0), u[:, 1] * 2.5],
                           np.c_[np.zeros(n), u[:, 0] * 3, u[:, 1] * 2.5],
                           np.c_[np.full(n, 4.0), u[:, 0] * 3, u[:, 1] * 2.5],
                           np.c_[1.5 + u[: n // 3, 0], 1.2 + 0.6 * u[: n // 3, 1], np.full(n // 3, 0.75)]])


def circle_path(f=100) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, f)
    return np.c_[2 + 0.8 * np.cos(t), 1.4 + 0.5 * np.sin(t), np.full(f, 1.2)]


def embedded_payload(page: str) -> dict:
    return json.loads(re.search(r'<script id="data" type="application/json">(.*?)</script>', page, re.S).group(1))


def decode(b64: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(b64), dtype="<f4").reshape(-1, 3)


def red_pixels(png) -> int:
    """Pixels within a small distance of the trajectory colour (viridis has no red, so only the path)."""
    rgb = imread(png)[..., :3]
    ref = np.array([int(TRAJECTORY_COLOR[k:k + 2], 16) / 255 for k in (1, 3, 5)])
    return int((np.abs(rgb - ref).sum(-1) < 0.12).sum())


# ------------------------------------------------------------------------------------ page contents

def test_page_embeds_the_points_exactly_and_is_self_contained(tmp_path):
    room, traj = toy_room(), circle_path()
    path = write_viewer_html({"ground truth": room, "few": room[:10]}, tmp_path / "v.html", title="toy",
                             trajectory=traj, max_points=100_000)
    page = path.read_text()
    for external in ("http://", "https://", "<script src", "<link", "@import"):
        assert external not in page
    data = embedded_payload(page)
    center = np.array(data["center"])
    gt, few = data["clouds"]
    assert (gt["name"], gt["count"], gt["shown"]) == ("ground truth", len(room), len(room))
    # Known answer: the embedded float32 positions plus the centre give back the input points.
    got = decode(gt["xyz"]) + center
    assert np.abs(np.sort(got, axis=0) - np.sort(room, axis=0)).max() < 1e-5
    assert np.allclose(decode(few["xyz"]) + center, room[:10], atol=1e-5)
    assert np.allclose(decode(data["trajectory"]) + center, traj, atol=1e-5)
    # The room box is the first cloud's (0.5/99.5 percentiles + 5 % margin): extents ~ 4 x 3 x 2.5 m; the
    # scene box holds it and every point, plus 3 % of its largest extent.
    room_box = np.subtract(*data["room"][::-1])
    assert np.allclose(room_box, [4.4, 3.4, 2.9], atol=0.06)
    assert np.allclose(data["extent"], room_box + 2 * 0.03 * room_box.max(), atol=1e-6)
    assert gt["outside"] == few["outside"] == 0


def test_page_subsamples_to_max_points_and_keeps_what_is_outside_the_room(tmp_path):
    room = toy_room()
    noisy = np.concatenate([room[:5000], [[50.0, 50.0, 50.0], [np.nan, 0, 0]]])
    data = viewer_payload({"room": room, "noisy": noisy}, max_points=2000)
    center = np.array(data["center"])
    room_shown = decode(data["clouds"][0]["xyz"]) + center
    assert data["clouds"][0]["shown"] == 2000 and len(room_shown) == 2000
    # every shown point is one of the inputs (a subset, not a resampling)
    from scipy.spatial import cKDTree

    assert cKDTree(room).query(room_shown)[0].max() < 1e-5
    # the stray point 50 m away is kept and counted outside the room, flagged for its own colour; the NaN is
    # dropped
    noisy = data["clouds"][1]
    noisy_shown = decode(noisy["xyz"]) + center
    assert noisy["count"] == 5001 and noisy["outside"] == 1 and len(noisy_shown) == 2000
    flags = np.frombuffer(base64.b64decode(noisy["out"]), "<f4")
    assert np.allclose(noisy_shown[flags == 1], [[50, 50, 50]], atol=1e-4) and flags.sum() == 1
    assert np.all(np.array(data["extent"]) > 50)   # the scene holds it


def test_names_cannot_break_out_of_the_page(tmp_path):
    name = "evil </script><script>alert(1)</script>"
    page = write_viewer_html({name: toy_room(100)}, tmp_path / "v.html", title="<b>t</b>").read_text()
    assert embedded_payload(page)["clouds"][0]["name"] == name
    assert "<title>&lt;b&gt;t&lt;/b&gt;</title>" in page
    assert page.count("<script") == 2  # the data block and the renderer, nothing injected


def test_bad_cloud_shape_names_the_cloud(tmp_path):
    with pytest.raises(ValueError, match="'flat'.*\\[N, 3\\]"):
        write_viewer_html({"flat": np.zeros(12)}, tmp_path / "v.html")


def test_scene_is_framed_on_the_first_cloud():
    room = toy_room()
    clutter = np.random.default_rng(1).uniform(-20, 20, (20000, 3))
    lo, hi = scene_bounds([room, clutter])
    pad = 0.05 * 4.0
    assert np.allclose(lo, [-pad, -pad, -pad], atol=0.03) and np.allclose(hi, [4 + pad, 3 + pad, 2.5 + pad], atol=0.03)
    lo2, hi2 = scene_bounds([room], trajectory=[[-1.0, 1.0, 1.0], [2.0, 5.0, 1.0]])
    assert lo2[0] < -1.0 and hi2[1] > 5.0  # the trajectory always fits


# ------------------------------------------------------------------------------------ PNG

def test_render_clouds_draws_every_panel_and_the_trajectory_in_red(tmp_path):
    room, traj = toy_room(), circle_path()
    clouds = {"ground truth": room, "noisy": room + np.random.default_rng(2).normal(0, 0.05, room.shape)}
    png = render_clouds(clouds, tmp_path / "a.png", title="toy", trajectory=traj)
    plain = render_clouds(clouds, tmp_path / "b.png", title="toy")
    rgb = imread(png)[..., :3]
    h, w = rgb.shape[:2]
    assert w > h > 500
    # each of the 2 x 2 panels has drawn (non-white) pixels
    for row in (slice(int(0.15 * h), int(0.5 * h)), slice(int(0.6 * h), int(0.9 * h))):
        for col in (slice(int(0.1 * w), int(0.4 * w)), slice(int(0.55 * w), int(0.85 * w))):
            assert (rgb[row, col].sum(-1) < 2.4).mean() > 0.02
    assert red_pixels(png) > 500 and red_pixels(plain) == 0


def test_render_clouds_copes_with_empty_and_flat_clouds(tmp_path):
    png = render_clouds({"empty": np.zeros((0, 3)), "flat": np.c_[np.random.rand(50, 2), np.zeros(50)]},
                        tmp_path / "e.png")
    assert imread(png).shape[0] > 100


# ------------------------------------------------------------------------------------ millipcd view

def test_view_ply_writes_png_next_to_it_and_html(tmp_path, capsys):
    ply = write_ply(tmp_path / "room.ply", toy_room(), intensity=np.ones(len(toy_room()), np.float32))
    assert main(["view", str(ply), "--html", str(tmp_path / "room.html")]) == 0
    assert (tmp_path / "room.png").stat().st_size > 10_000
    data = embedded_payload((tmp_path / "room.html").read_text())
    assert [c["name"] for c in data["clouds"]] == ["room"] and data["trajectory"] is None
    assert "room.png" in capsys.readouterr().out


def test_view_capture_shows_ground_truth_coarse_cloud_and_trajectory(tmp_path):
    from millipcd.radar import IWR6843ISK
    from millipcd.testing.synthetic import look_at, write_point_target_capture

    targets = np.array([[3.0, 0.3, 1.0], [3.0, -0.4, 1.2], [2.5, 0.0, 0.6]])
    poses = np.stack([look_at([0.0, 0.1 * k, 1.0], [3.0, 0.0, 1.0]) for k in range(4)])
    cap = write_point_target_capture(tmp_path / "scan.capture.h5", IWR6843ISK, targets, poses, noise_std=1e-4)
    assert main(["view", str(cap), "--no-progress", "--html", str(tmp_path / "scan.html")]) == 0
    data = embedded_payload((tmp_path / "scan.html").read_text())
    center = np.array(data["center"])
    assert [c["name"] for c in data["clouds"]] == ["ground truth", "coarse (backprojection)"]
    assert np.allclose(decode(data["clouds"][0]["xyz"]) + center, targets, atol=1e-5)
    assert np.allclose(decode(data["trajectory"]) + center, poses[:, :3, 3], atol=1e-5)
    assert red_pixels(tmp_path / "scan.png") > 20  # default PNG name: the capture's, without .capture.h5


def test_view_capture_without_imaging(tmp_path):
    from millipcd.radar import IWR6843ISK
    from millipcd.testing.synthetic import look_at, write_point_target_capture

    poses = np.stack([look_at([0.0, 0.1 * k, 1.0], [3.0, 0.0, 1.0]) for k in range(3)])
    cap = write_point_target_capture(tmp_path / "s.capture.h5", IWR6843ISK, [[3.0, 0.0, 1.0]], poses)
    clouds, traj = clouds_of_file(cap, image=False)
    assert list(clouds) == ["ground truth"] and np.allclose(traj, poses[:, :3, 3])


@pytest.mark.parametrize("content, message", [
    (b"hello", "neither a PLY file nor an HDF5 capture"),
    (None, "no such file"),
    (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n", "unreadable PLY file"),
    (b"\x89HDF\r\n\x1a\n" + bytes(100), "capture"),  # HDF5 magic, but not a readable capture
])
def test_view_bad_input_is_one_line_naming_the_file(tmp_path, capsys, content, message):
    bad = tmp_path / "bad.ply"
    if content is not None:
        bad.write_bytes(content)
    assert main(["view", str(bad)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and message in err


# ------------------------------------------------------------------------------------ in a browser

@needs_chromium
def test_viewer_loads_and_draws_in_headless_chromium(tmp_path):
    clouds = {"ground truth": toy_room(), "traditional": toy_room(300, seed=1), "MilliPCD": toy_room(1500, seed=2)}
    page = write_viewer_html(clouds, tmp_path / "v.html", title="toy", trajectory=circle_path(), max_points=8000)
    shown = sum(c["shown"] for c in embedded_payload(page.read_text())["clouds"])
    r = browser_check(page, screenshot=tmp_path / "shot.png")
    assert r["status"] == "drawn", r
    assert r["errors"] == 0 and r["console_errors"] == [], r
    assert r["points_drawn"] == shown == 8000 + len(clouds["traditional"]) + len(clouds["MilliPCD"])
    assert r["lit_pixels"] > 5000, r  # pixels other than background reached the canvas
    assert r["screenshot_lit_fraction"] > 0.01, r  # ... and the screen
    over = browser_check(page, fragment="overlay,cloud")  # the other layout and colouring
    assert (over["status"], over["points_drawn"], over["errors"], over["console_errors"]) == ("drawn", shown, 0, [])
    assert over["lit_pixels"] > 5000


# Played in the page after it loaded: hide the first cloud, orbit, zoom out, pan; record what was drawn.
# Each step calls the page's draw() itself rather than waiting for the animation frame the event asked for,
# so the result does not depend on how many frames headless Chromium runs before it dumps the DOM.
INTERACTION = """<script>
(() => {
  const b = document.body, c = document.getElementById("gl");
  const drag = (dx, dy, opt) => {
    c.dispatchEvent(new PointerEvent("pointerdown", {clientX: 700, clientY: 400, pointerId: 1, ...opt}));
    c.dispatchEvent(new PointerEvent("pointermove", {clientX: 700 + dx, clientY: 400 + dy, pointerId: 1, ...opt}));
    c.dispatchEvent(new PointerEvent("pointerup", {pointerId: 1}));
    draw();
  };
  b.dataset.camera0 = b.dataset.camera;
  document.querySelector("#clouds input").click(); draw(); b.dataset.hidden = b.dataset.pointsDrawn;
  document.querySelector("#clouds input").click();
  drag(60, 30, {button: 0}); b.dataset.orbited = b.dataset.camera;
  c.dispatchEvent(new WheelEvent("wheel", {deltaY: 500, cancelable: true})); draw(); b.dataset.zoomed = b.dataset.camera;
  drag(80, 0, {button: 0, shiftKey: true}); b.dataset.panned = b.dataset.camera;
  b.dataset.done = b.dataset.pointsDrawn;
})();
</script></body>"""


@needs_chromium
def test_viewer_responds_to_checkbox_orbit_zoom_and_pan(tmp_path):
    clouds = {"a": toy_room(500), "b": toy_room(200, seed=1)}
    page = write_viewer_html(clouds, tmp_path / "v.html")
    page.write_text(page.read_text().replace("</body>", INTERACTION))
    r = browser_check(page)
    assert r["errors"] == 0 and r["console_errors"] == [], r
    at = r["attributes"]
    cam = {k: np.array(json.loads(at[k])) for k in ("camera0", "orbited", "zoomed", "panned")}
    assert int(at["hidden"]) == len(clouds["b"]) and int(at["done"]) == len(clouds["a"]) + len(clouds["b"])
    assert cam["orbited"][0] < cam["camera0"][0] and cam["orbited"][1] > cam["camera0"][1]  # yaw, pitch moved
    assert np.allclose(cam["orbited"][2:], cam["camera0"][2:])
    assert cam["zoomed"][2] > 1.5 * cam["orbited"][2]  # wheel down: farther away
    assert np.abs(cam["panned"][3:] - cam["zoomed"][3:]).max() > 0.1 and np.allclose(cam["panned"][:3], cam["zoomed"][:3])


@needs_chromium
def test_browser_check_catches_a_failing_page(tmp_path):
    page = write_viewer_html({"room": toy_room(200)}, tmp_path / "v.html")
    page.write_text(page.read_text().replace("try { init(); }", "notDefined(); try { init(); }"))
    r = browser_check(page, screenshot=tmp_path / "shot.png")
    assert r["status"] != "drawn" and r["errors"] >= 1 and "notDefined" in r["error_text"]
    assert any("notDefined" in line for line in r["console_errors"])
    assert r["screenshot_lit_fraction"] < 0.001


@needs_chromium
def test_every_cloud_is_inside_the_first_view_in_each_colour_mode(tmp_path):
    from millipcd.pointcloud import PointCloud

    rng = np.random.default_rng(3)
    room = toy_room()
    coarse = np.concatenate([toy_room(400, seed=4), [[9.0, -4.0, 3.5], [-3.0, 7.0, -1.0]]])   # two ghosts
    attrs = {"snr_db": rng.uniform(10, 30, len(coarse)).astype(np.float32),
             "intensity": rng.uniform(1, 100, len(coarse)).astype(np.float32),
             "frame": rng.integers(0, 20, len(coarse)).astype(np.int32)}
    poses = np.stack([np.eye(4)] * 20)
    poses[:, :3, 3] = circle_path(20)
    clouds = {"ground truth": room, "coarse": PointCloud(coarse, attrs), "MilliPCD": toy_room(1500, seed=2)}
    page = write_viewer_html(clouds, tmp_path / "v.html", trajectory=circle_path(20), poses=poses)
    data = embedded_payload(page.read_text())
    assert data["clouds"][1]["outside"] == 2 and data["frames"] == 20
    assert sorted(data["clouds"][1]["attrs"]) == ["frame", "intensity", "snr_db"]
    for fragment in ("", "overlay", "snr_db", "intensity", "frame", "cloud", "frame=5"):
        r = browser_check(page, size=(1280, 800), fragment=fragment)
        assert r["status"] == "drawn" and r["errors"] == 0 and r["console_errors"] == [], (fragment, r)
        assert r["attributes"]["points-outside-view"] == "0", (fragment, r["attributes"])
        assert r["lit_pixels"] > 3000, (fragment, r)
