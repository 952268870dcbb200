"""The recording the grid scan is compared with: where it lies, the view shared by the radar and the depth
camera, the imaging grid over that view, and the check that a capture was imported from it."""

from __future__ import annotations

from pathlib import Path

from millipcd.imaging.grid import ImagingConfig

RECORDING_NAME = "iwr6843isk_sar_grid_zhuoming34"
# the recording's one ZED Mini depth image, relative to its folder
DEPTH_FILE = Path("depth") / "depth000001.mat"
# The field of view shared by the radar image and the ZED Mini's 720p image (f = 700 px: +-42.4 deg
# horizontally, +-27.2 deg vertically), and the range that holds the scene (the wall at ~3.2 m).
FOV_DEG = (40.0, 25.0)
R_MIN, R_MAX = 0.5, 4.0
COARSE_DYNAMIC_RANGE_DB = 30.0   # the aperture's Hann taper puts sidelobes near -30 dB: keep 30 dB of the image


def default_recording() -> Path:
    """``../shared/testdata/real_captures/iwr6843isk_sar_grid_zhuoming34`` next to the checkout."""
    return Path(__file__).resolve().parents[3].parent / "shared" / "testdata" / "real_captures" / RECORDING_NAME


def aperture_config(dr: float | None = None) -> ImagingConfig:
    """Imaging grid of the synthetic aperture: 0.5-4 m in range-resolution steps, +-40 deg azimuth in 2 deg
    (24-channel horizontal aperture: 4.8 deg resolution), +-25 deg elevation in 1 deg (64 vertical positions
    at lambda/2, two-way: 1.2 deg at -3 dB with the Hann taper); detection as the per-frame default (12 dB SNR,
    20 dB dynamic range, local maxima)."""
    return ImagingConfig(r_min=R_MIN, r_max=R_MAX, dr=dr, az_limits=(-FOV_DEG[0], FOV_DEG[0]), az_step=2.0,
                         el_limits=(-FOV_DEG[1], FOV_DEG[1]), el_step=1.0)


def check_grid_capture(cap, recording) -> None:
    """An InputError naming the capture unless its provenance says `hw import-grid` made it of ``recording``
    (its folder or one inside it, such as RECORDING/sardata; or a folder of that name moved elsewhere):
    grid-scan compares a capture with that recording's depth image, so any other gives figures of an unrelated
    scene."""
    from millipcd.errors import InputError

    prov = cap.provenance
    generator, folder = str(prov.get("generator", "")), prov.get("folder")
    made_by = f"made by {generator!r}" if generator else f"a {cap.source or 'unknown'} capture with no generator"
    if "hw import-grid" not in generator or not folder:
        raise InputError(f"{cap.path}: not a grid recording ({made_by}); grid-scan takes a capture that "
                         f"`millipcd hw import-grid` made from {recording}")
    folder, rec = Path(folder), Path(recording)
    inside = rec.resolve() in (folder.resolve(), *folder.resolve().parents)
    if not inside and rec.name not in (folder.name, folder.parent.name):
        raise InputError(f"{cap.path}: a grid recording of {folder}, not of {recording} (pass the recording that "
                         f"holds it as --recording)")
