"""Patch datasets for training (the format of docs/CONTRACTS.md, "Patch dataset").

``PatchDataset(data_dir, split)`` reads ``dataset.json`` and its ``.npz`` patches; items are dicts with
``input float32 [N_in, 3]`` and ``gt float32 [N_out, 3]`` (patch frame, metres) and ``index``.
Augmentation (rotation about z, translation) is seeded by (seed, epoch, index), so a resumed run sees the
same samples as an uninterrupted one. ``write_patch``/``write_manifest`` write the format;
``write_toy_dataset`` makes a small synthetic one (noisy samples of boxes and room corners) for tests,
benchmarks and smoke runs.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import torch

FORMAT_VERSION = 1
SPLITS = ("train", "val", "test")


def manifest_hash(data_dir) -> str:
    """sha256 (hex) of ``DATA_DIR/dataset.json``: identifies the dataset a checkpoint was trained on."""
    return hashlib.sha256((Path(data_dir) / "dataset.json").read_bytes()).hexdigest()


def read_manifest(data_dir) -> dict:
    """Parsed and checked ``dataset.json``; one-line ``FileNotFoundError``/``ValueError`` naming the file."""
    path = Path(data_dir) / "dataset.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no dataset manifest (expected a patch dataset directory)")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(manifest, dict) or manifest.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path}: format_version must be {FORMAT_VERSION}")
    for key in ("input_points", "output_points", "patches"):
        if key not in manifest:
            raise ValueError(f"{path}: missing '{key}'")
    for i, p in enumerate(manifest["patches"]):
        if not isinstance(p, dict) or "file" not in p or p.get("split") not in SPLITS:
            raise ValueError(f"{path}: patches[{i}] needs 'file' and 'split' in {list(SPLITS)}")
    return manifest


def random_rigid_z(rng: np.random.Generator, max_translation: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotation ``float32 [3, 3]`` about z by a uniform angle and translation ``float32 [3]`` uniform in
    ±max_translation [m] per axis."""
    a = rng.uniform(0.0, 2.0 * math.pi)
    c, s = math.cos(a), math.sin(a)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=np.float32)
    return rot, rng.uniform(-max_translation, max_translation, 3).astype(np.float32)


class PatchDataset(torch.utils.data.Dataset):
    """Patches of one split. ``augment``: rotate about z (uniform angle) and translate (uniform within
    ``max_translation`` m per axis) input and gt together, drawn from ``(seed, epoch, index)``;
    call :meth:`set_epoch` before each epoch."""

    def __init__(self, data_dir, split: str = "train", augment: bool = False, seed: int = 0,
                 max_translation: float = 0.2):
        if split not in SPLITS:
            raise ValueError(f"split must be one of {list(SPLITS)}, got {split!r}")
        self.root = Path(data_dir)
        self.manifest = read_manifest(self.root)
        self.input_points = int(self.manifest["input_points"])
        self.output_points = int(self.manifest["output_points"])
        self.files = [self.root / p["file"] for p in self.manifest["patches"] if p["split"] == split]
        self.split, self.augment, self.seed, self.max_translation = split, augment, seed, max_translation
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.files)

    def load_intensity(self, i: int) -> np.ndarray:
        """``float32 [N_in]`` intensity of patch i's input points (ones for files without it)."""
        with np.load(self.files[i]) as z:
            return (z["input_intensity"].astype(np.float32) if "input_intensity" in z
                    else np.ones(self.input_points, np.float32))

    def load(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """``(input float32 [N_in, 3], gt float32 [N_out, 3])`` of patch i, checked against the manifest."""
        path = self.files[i]
        if not path.is_file():
            raise FileNotFoundError(f"{path}: patch file listed in {self.root / 'dataset.json'} is missing")
        with np.load(path) as z:
            for key in ("input", "gt"):
                if key not in z:
                    raise ValueError(f"{path}: missing array '{key}'")
            x, gt = z["input"].astype(np.float32), z["gt"].astype(np.float32)
        if x.shape != (self.input_points, 3):
            raise ValueError(f"{path}: input has shape {list(x.shape)}, manifest says [{self.input_points}, 3]")
        if gt.shape != (self.output_points, 3):
            raise ValueError(f"{path}: gt has shape {list(gt.shape)}, manifest says [{self.output_points}, 3]")
        if not (np.isfinite(x).all() and np.isfinite(gt).all()):
            raise ValueError(f"{path}: non-finite coordinates")
        return x, gt

    def __getitem__(self, i: int) -> dict:
        x, gt = self.load(i)
        if self.augment:
            rot, shift = random_rigid_z(np.random.default_rng([self.seed, self.epoch, i]), self.max_translation)
            x, gt = x @ rot.T + shift, gt @ rot.T + shift
        return {"input": torch.from_numpy(np.ascontiguousarray(x)),
                "gt": torch.from_numpy(np.ascontiguousarray(gt)), "index": i,
                "intensity": torch.from_numpy(self.load_intensity(i))}


def write_patch(path, input, gt, origin=(0.0, 0.0, 0.0), input_intensity=None, positions=None) -> None:
    """Write one patch ``.npz``: ``input float32 [N_in, 3]`` and ``gt float32 [N_out, 3]`` (patch frame, m),
    ``origin float64 [3]`` (world position of the patch frame), ``input_intensity float32 [N_in]``
    (ones when not given), ``positions float32 [F, 3]`` (the patch's radar positions, patch frame; left
    out when not given)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    x = np.asarray(input, dtype=np.float32)
    inten = np.ones(len(x), np.float32) if input_intensity is None else np.asarray(input_intensity, np.float32)
    extra = {} if positions is None else {"positions": np.asarray(positions, np.float32).reshape(-1, 3)}
    np.savez(path, input=x, input_intensity=inten, gt=np.asarray(gt, dtype=np.float32),
             origin=np.asarray(origin, dtype=np.float64), **extra)


def read_positions(path) -> np.ndarray | None:
    """``float32 [F, 3]`` radar positions stored in a patch file (patch frame, m), or None for patches
    written before they were stored."""
    with np.load(path) as z:
        return z["positions"].astype(np.float32) if "positions" in z else None


def write_manifest(data_dir, patches: list[dict], input_points: int, output_points: int, **extra) -> Path:
    """Write ``DATA_DIR/dataset.json``; ``patches`` entries hold at least ``file`` (relative) and ``split``."""
    path = Path(data_dir) / "dataset.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    manifest = {"format_version": FORMAT_VERSION, "input_points": input_points,
                "output_points": output_points, **extra, "patches": patches}
    path.write_text(json.dumps(manifest, indent=1))
    return path


def _sample_box_surface(rng, n, size, open_top=False) -> np.ndarray:
    """``float [n, 3]`` uniform on the faces of an axis-aligned box of ``size [3]`` m centred at 0
    (without the top face when ``open_top``: a room corner seen from inside)."""
    faces = [(ax, sgn) for ax in range(3) for sgn in (-1.0, 1.0) if not (open_top and ax == 2 and sgn > 0)]
    areas = np.array([np.prod(np.delete(size, ax)) for ax, _ in faces])
    which = rng.choice(len(faces), n, p=areas / areas.sum())
    pts = rng.uniform(-0.5, 0.5, (n, 3)) * size
    for f, (ax, sgn) in enumerate(faces):
        pts[which == f, ax] = sgn * 0.5 * size[ax]
    return pts


def toy_patch(rng: np.random.Generator, input_points: int, output_points: int,
              noise: float = 0.05, outliers: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """A synthetic patch: ``(input float32 [N_in, 3], gt float32 [N_out, 3])`` in metres.

    gt: uniform samples of a random box (0.4-1.5 m sides) or an open room box (1.5-3 m); input: other
    samples of the same surfaces with Gaussian noise ``noise`` m, a fraction ``outliers`` replaced by
    uniform points in the bounding box — a crude stand-in for radar clutter.
    """
    room = rng.random() < 0.5
    size = rng.uniform(1.5, 3.0, 3) if room else rng.uniform(0.4, 1.5, 3)
    gt = _sample_box_surface(rng, output_points, size, open_top=room)
    x = _sample_box_surface(rng, input_points, size, open_top=room) + rng.normal(0, noise, (input_points, 3))
    bad = rng.random(input_points) < outliers
    x[bad] = rng.uniform(-0.6, 0.6, (bad.sum(), 3)) * size
    return x.astype(np.float32), gt.astype(np.float32)


def write_toy_dataset(data_dir, n_train: int = 8, n_val: int = 2, input_points: int = 256,
                      output_points: int = 512, seed: int = 0, **toy_kwargs) -> Path:
    """Write a synthetic patch dataset (:func:`toy_patch`) in the contract format; returns its directory."""
    rng = np.random.default_rng(seed)
    patches = []
    for i in range(n_train + n_val):
        x, gt = toy_patch(rng, input_points, output_points, **toy_kwargs)
        rel = f"patches/toy/{i:05d}.npz"
        write_patch(Path(data_dir) / rel, x, gt)
        patches.append({"file": rel, "split": "train" if i < n_train else "val", "room": "toy",
                        "capture": "toy", "frames": [0, 0]})
    write_manifest(data_dir, patches, input_points, output_points, poses=0, source="toy")
    return Path(data_dir)
