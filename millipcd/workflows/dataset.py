"""Patch datasets built from simulated rooms (``millipcd dataset build``) or real captures
(``millipcd dataset from-captures``), in the format of docs/CONTRACTS.md.

Layout of a dataset folder::

    build.json                 the settings; a later build into the folder must use the same ones
    rooms/room_00007/          scene folder (scenes/)                       [build only]
    captures/room_00007.capture.h5   simulated scan (resumable)             [build only]
    patches/room_00007/00000.npz     one file per patch, written to a temporary name and renamed
    patches/room_00007/done.json     the room's patch list: written last, so a room is complete iff it exists
    dataset.json               the manifest, assembled from every done.json (sorted, no timestamps)

Every room is one independent task (local processes, or Ray tasks with ``ray_address``): it writes only
its own files, skips what is already complete, and resumes a half-simulated capture. The manifest is
rebuilt from what exists after the tasks, so an interrupted build, two builds into one folder, or a
crashed worker never leave a corrupt manifest, and a resumed build ends with the same manifest as an
uninterrupted one. Rooms are split by index with a repeating pattern (default 8 train : 1 val : 1 test),
so no room is in two splits and adding rooms never moves an existing room to another split.
"""

from __future__ import annotations

import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from millipcd.data import FORMAT_VERSION, write_patch
from millipcd.options import NO_OPTION, nested, option
from millipcd.patches import PatchConfig, make_patches


@dataclass(frozen=True)
class BuildConfig:
    """The settings of ``millipcd dataset build`` (each field's metadata, ``millipcd.options``, makes its option
    or says it has none)."""

    style: str = field(default="A", metadata=option("A: modern office, B: older concrete building",
                                                    choices=("A", "B")))
    rooms: int = field(default=10, metadata=option("rooms to generate", lo=1))
    seed: int = field(default=0, metadata=option("seed of the rooms, their scans and the patch sampling", lo=0))
    patch: PatchConfig = field(default_factory=PatchConfig, metadata=nested())
    patches_per_room: int = field(default=2, metadata=option("scan length in patches of --poses frames", lo=1))
    fps: float = field(default=50.0, metadata=option("frames per second", lo=0, lo_open=True))
    split: tuple[int, int, int] = field(default=(8, 1, 1), metadata=option(
        "train:val:test pattern cycled over room index (0:0:1: all test)", metavar="TRAIN:VAL:TEST"))
    # extra sim.SimConfig fields (e.g. {"num_loops": 2}); the command line sets --loops and --rays
    sim: dict = field(default_factory=dict, metadata=NO_OPTION)

    def to_dict(self) -> dict:
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_dict(cls, d: dict) -> "BuildConfig":
        d = dict(d)
        p = dict(d.pop("patch", {}))
        if "fov" in p:
            p["fov"] = tuple(p["fov"])
        return cls(patch=PatchConfig(**p), split=tuple(d.pop("split", (8, 1, 1))), **d)

    def identity(self) -> dict:
        """The settings that determine the files (everything but the number of rooms)."""
        d = self.to_dict()
        d.pop("rooms")
        return d


def split_of(index: int, pattern=(8, 1, 1)) -> str:
    """Split of room ``index``: the pattern train:val:test repeated over room indices."""
    n_train, n_val, n_test = pattern
    r = index % (n_train + n_val + n_test)
    return "train" if r < n_train else ("val" if r < n_train + n_val else "test")


def room_name(index: int) -> str:
    return f"room_{index:05d}"


def room_seed(seed: int, index: int) -> int:
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0] % (2 ** 31))


def _write_json_atomic(path: Path, obj) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    os.replace(tmp, path)


def _write_patches(out: Path, name: str, capture_path: Path, cap, visible, cfg: PatchConfig, seed: int,
                   split: str, extra: dict) -> dict:
    """Image a capture, cut it into patches, write them and the room's done.json; returns that record."""
    from millipcd.imaging import image_capture

    pdir = out / "patches" / name
    pdir.mkdir(parents=True, exist_ok=True)
    coarse = image_capture(cap, mode="frame", progress=False)
    entries, skipped = [], []
    for k, patch in make_patches(coarse, cap.world_T_radar, cap.ground_truth, visible, cfg, seed, skipped):
        final = pdir / f"{k:05d}.npz"
        tmp = pdir / f".{k:05d}.{os.getpid()}.tmp.npz"
        write_patch(tmp, patch.input, patch.gt, patch.origin, patch.input_intensity, patch.positions)
        os.replace(tmp, final)
        entries.append({"file": str(final.relative_to(out)), "split": split, "room": name,
                        "capture": str(capture_path.relative_to(out)) if capture_path.is_relative_to(out)
                        else str(capture_path), "frames": list(patch.frames),
                        "coarse_points": patch.coarse_points, "visible_points": patch.visible_points, **extra})
    record = {"room": name, "split": split, "patches": entries,
              "skipped": [{"index": k, "frames": list(f), "reason": r} for k, f, r in skipped]}
    _write_json_atomic(pdir / "done.json", record)
    return record


def sim_config(cfg: BuildConfig, seed: int):
    """The simulator settings of one room: long enough for the patches, plus ``cfg.sim`` overrides."""
    from sim.raytrace import TraceOptions
    from sim.simulate import SimConfig
    from sim.trajectory import HandheldStyle

    extra = dict(cfg.sim)
    if isinstance(extra.get("trace"), dict):
        extra["trace"] = TraceOptions(**extra["trace"])
    if isinstance(extra.get("style"), dict):
        style = {k: tuple(v) if isinstance(v, list) else v for k, v in extra["style"].items()}
        extra["style"] = HandheldStyle(**style)
    frames = cfg.patches_per_room * cfg.patch.poses
    return SimConfig(seconds=frames / cfg.fps, fps=cfg.fps, seed=seed, **extra)


def build_room(out, index: int, config: dict, progress: bool = False) -> dict:
    """One task: scene -> simulated capture -> patches for room ``index``. Idempotent and resumable.
    Without progress (a worker's task) torch runs on one thread meanwhile."""
    import torch

    out, cfg = Path(out), BuildConfig.from_dict(config)
    name = room_name(index)
    done = out / "patches" / name / "done.json"
    if done.exists():
        return json.loads(done.read_text())
    threads = torch.get_num_threads()
    if progress is False:
        torch.set_num_threads(1)  # one task per core
    try:
        return _build_room(out, index, cfg, name, progress)
    finally:
        torch.set_num_threads(threads)   # an in-process caller gets its setting back


def _build_room(out: Path, index: int, cfg: "BuildConfig", name: str, progress: bool) -> dict:
    import scenes
    from millipcd.capture import Capture
    from sim.simulate import simulate

    seed = room_seed(cfg.seed, index)
    room_dir = out / "rooms" / name
    if not (room_dir / "room.json").exists():
        tmp = out / "rooms" / f".{name}.{os.getpid()}.tmp"
        scenes.generate(seed, style=cfg.style).save(tmp, preview=False)   # previews cost ~10 s a room
        if (room_dir / "room.json").exists():      # another worker finished it meanwhile
            import shutil
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            if room_dir.exists():                  # a half-written folder of a crashed worker
                import shutil
                shutil.rmtree(room_dir)
            os.replace(tmp, room_dir)
    capture_path = out / "captures" / f"{name}.capture.h5"
    capture_path.parent.mkdir(parents=True, exist_ok=True)
    frames = cfg.patches_per_room * cfg.patch.poses
    sim_cfg = sim_config(cfg, seed)
    sim_done = False
    if capture_path.exists():
        try:
            with Capture(capture_path) as c:
                sim_done = c.num_frames >= frames and c.ground_truth is not None
        except ValueError:
            sim_done = False
            try:
                Capture(capture_path, truncated_ok=True).close()
            except ValueError:
                # a worker killed (e.g. by a segfault) before it wrote a whole frame block leaves a file that
                # holds no frame to resume from: simulate the room again
                capture_path.unlink()
    if not sim_done:
        simulate(room_dir, capture_path, sim_cfg, resume=capture_path.exists(), progress=progress)
    room = scenes.load(room_dir)
    with Capture(capture_path) as cap:
        if cap.ground_truth is None:
            raise ValueError(f"{capture_path}: simulated capture has no ground truth")
        gt = cap.ground_truth

        def visible(poses):
            return scenes.visible_points(room, poses, fov=cfg.patch.fov, max_range=cfg.patch.max_range, points=gt)

        return _write_patches(out, name, capture_path, cap, visible, cfg.patch, seed,
                              split_of(index, cfg.split), {"style": cfg.style, "room_seed": seed})


def assemble_manifest(out, config: BuildConfig | None = None) -> Path:
    """Write ``dataset.json`` from every ``patches/*/done.json`` (sorted by room)."""
    out = Path(out)
    build = json.loads((out / "build.json").read_text()) if (out / "build.json").exists() else {}
    patches, skipped, rooms = [], [], []
    for done in sorted((out / "patches").glob("*/done.json")):
        rec = json.loads(done.read_text())
        rooms.append({"room": rec["room"], "split": rec["split"], "patches": len(rec["patches"])})
        patches += rec["patches"]
        skipped += [{"room": rec["room"], **s} for s in rec["skipped"]]
    p = (config.patch if config else None)
    manifest = {"format_version": FORMAT_VERSION,
                "input_points": p.input_points if p else build.get("patch", {}).get("input_points"),
                "output_points": p.output_points if p else build.get("patch", {}).get("output_points"),
                "poses": p.poses if p else build.get("patch", {}).get("poses"),
                "build": build, "rooms": rooms,
                "counts": {s: sum(1 for q in patches if q["split"] == s) for s in ("train", "val", "test")},
                "skipped": skipped, "patches": patches}
    path = out / "dataset.json"
    _write_json_atomic(path, manifest)
    return path


def _check_build_json(out: Path, cfg: BuildConfig):
    path = out / "build.json"
    if path.exists():
        old = json.loads(path.read_text())
        if BuildConfig.from_dict(old).identity() != cfg.identity():
            raise ValueError(f"{path}: the folder was built with other settings ({json.dumps(old)}); "
                             "use another output folder")
        if old.get("rooms", 0) >= cfg.rooms:
            return
    out.mkdir(parents=True, exist_ok=True)
    _write_json_atomic(path, cfg.to_dict())


# What a room's task may fail with and the build goes on without it (reported in the manifest's
# ``_errors``), whichever way rooms run: bad data (ValueError), the simulator's or a dead worker's
# RuntimeError (a broken process pool is one), files (OSError). Anything else is a bug: it stops the build.
ROOM_ERRORS = (ValueError, RuntimeError, OSError)


def build_dataset(out, config: BuildConfig, workers: int = 1, ray_address: str | None = None,
                  progress: bool = True) -> dict:
    """Build (or resume) a simulated dataset of ``config.rooms`` rooms in ``out``; returns the manifest.
    A room whose task raises one of :data:`ROOM_ERRORS` is skipped and named in ``_errors``, with one
    worker or several alike."""
    from tqdm.auto import tqdm

    out = Path(out)
    _check_build_json(out, config)
    todo = [i for i in range(config.rooms) if not (out / "patches" / room_name(i) / "done.json").exists()]
    cfg = config.to_dict()
    t0 = time.time()
    errors = []
    bar = tqdm(total=config.rooms, initial=config.rooms - len(todo), unit="room", desc="dataset",
               disable=not progress)
    if ray_address:
        import ray

        if ray_address == "local":   # a throw-away instance on this machine, one worker per process slot
            ray.init(num_cpus=max(1, workers), ignore_reinit_error=True, log_to_driver=False,
                     include_dashboard=False)
        else:
            ray.init(address=ray_address, ignore_reinit_error=True, log_to_driver=False)
        task = ray.remote(build_room)
        refs = {task.remote(str(out), i, cfg): i for i in todo}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            try:
                ray.get(ready[0])
            except ROOM_ERRORS as e:      # Ray's task error also derives from the task's exception type
                errors.append(f"{room_name(refs[ready[0]])}: {e}")
            bar.update(1)
    elif workers <= 1:
        for i in todo:
            try:
                build_room(out, i, cfg, progress=progress)
            except ROOM_ERRORS as e:
                errors.append(f"{room_name(i)}: {e}")
            bar.update(1)
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(build_room, str(out), i, cfg): i for i in todo}
            for fut in as_completed(futures):
                try:
                    fut.result()
                except ROOM_ERRORS as e:
                    errors.append(f"{room_name(futures[fut])}: {e}")
                bar.update(1)
    bar.close()
    assemble_manifest(out, config)
    manifest = json.loads((out / "dataset.json").read_text())
    manifest["_wall_s"] = time.time() - t0
    manifest["_errors"] = errors
    return manifest


def derive_dataset(src, out, workers: int = 1, progress: bool = True, **patch) -> dict:
    """Re-cut the simulated dataset ``src`` with other patch settings (``patch``: PatchConfig fields, e.g.
    ``poses=500`` or ``output_points=4096``) into ``out``, re-using its rooms and captures (linked, never
    written) instead of simulating again: the same rooms in the same splits, so variants of a study differ
    only in what they change. Resumable like ``build_dataset``; returns the manifest."""
    from dataclasses import replace

    src, out = Path(src).resolve(), Path(out)
    build = json.loads((src / "build.json").read_text()) if (src / "build.json").exists() else {}
    if "style" not in build:
        raise ValueError(f"{src / 'build.json'}: not a simulated dataset (millipcd dataset build)")
    base = BuildConfig.from_dict(build)
    frames = base.patches_per_room * base.patch.poses   # what every capture of src holds
    new_patch = replace(base.patch, **patch)
    if new_patch.poses > frames:
        raise ValueError(f"{src}: its captures have {frames} frames, fewer than {new_patch.poses} poses per patch")
    rooms = {r["room"] for r in json.loads((src / "dataset.json").read_text())["rooms"]}
    missing = [room_name(i) for i in range(base.rooms) if room_name(i) not in rooms]
    if missing:
        raise ValueError(f"{src / 'dataset.json'}: rooms {missing[:3]} are not built; finish that build first")
    # patches_per_room only sets how many frames a capture must have (sim_config): keep it within src's
    cfg = replace(base, patch=new_patch, patches_per_room=frames // new_patch.poses)
    out.mkdir(parents=True, exist_ok=True)
    for sub in ("rooms", "captures"):
        link = out / sub
        if not link.exists():
            link.symlink_to((src / sub).resolve(), target_is_directory=True)
        elif link.resolve() != (src / sub).resolve():
            raise ValueError(f"{link}: exists and is not {src / sub}; use another output folder")
    return build_dataset(out, cfg, workers=workers, progress=progress)


def dataset_from_captures(captures, out, patch: PatchConfig = PatchConfig(), split: str = "train",
                          seed: int = 0, progress: bool = True) -> dict:
    """Patches of real (or any) captures with ground truth. Visibility: field of view and range of the
    patch's poses (a phone's point cloud has no mesh to ray-cast against; ``hw import`` already kept only
    the part of the cloud visible along the whole trajectory)."""
    from tqdm.auto import tqdm

    from millipcd.capture import Capture
    from scenes.visibility import in_field_of_view, key_poses

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for i, path in enumerate(tqdm(list(captures), unit="capture", desc="from-captures", disable=not progress)):
        path = Path(path).resolve()
        name = f"{i:03d}_{path.name.removesuffix('.capture.h5')}"
        if (out / "patches" / name / "done.json").exists():
            continue
        with Capture(path) as cap:
            if cap.ground_truth is None:
                raise ValueError(f"{path}: capture has no ground truth (import it with --cloud)")
            gt = cap.ground_truth

            def visible(poses):
                mask = np.zeros(len(gt), bool)
                for k in key_poses(poses):
                    mask |= in_field_of_view(gt, poses[k], patch.fov, patch.max_range)
                return mask

            _write_patches(out, name, path, cap, visible, patch, seed, split, {"source": cap.source})
    _write_json_atomic(out / "build.json", {"from_captures": [str(Path(c).resolve()) for c in captures],
                                            "patch": asdict(patch), "split": split, "seed": seed})
    assemble_manifest(out, BuildConfig(patch=patch))
    return json.loads((out / "dataset.json").read_text())


def merge_datasets(sources, out) -> dict:
    """One patch dataset ``out`` whose patches are those of every folder in ``sources`` (e.g. a style-A and
    a style-B build), each kept in its split; ``out/patches/<i>`` links to source i's ``patches``, nothing
    is copied. The sources must share their point counts, poses and ground-truth range (the patch
    settings a model and its evaluation read from the manifest). Returns the manifest."""
    out = Path(out)
    sources = [Path(s).resolve() for s in sources]
    manifests = []
    for src in sources:
        path = src / "dataset.json"
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no dataset manifest")
        manifests.append(json.loads(path.read_text()))
    keys = ("input_points", "output_points", "poses")
    for src, m in zip(sources[1:], manifests[1:]):
        for k in keys:
            if m.get(k) != manifests[0].get(k):
                raise ValueError(f"{src / 'dataset.json'}: {k} {m.get(k)} differs from {sources[0]}'s {manifests[0].get(k)}")
        a, b = ((x.get("build") or {}).get("patch") or {} for x in (manifests[0], m))
        for k in ("max_range", "input_max_range", "fov"):
            if a.get(k) != b.get(k):
                raise ValueError(f"{src / 'dataset.json'}: patch setting {k} {b.get(k)} differs from "
                                 f"{sources[0]}'s {a.get(k)}")
    (out / "patches").mkdir(parents=True, exist_ok=True)
    patches, rooms = [], []
    for i, (src, m) in enumerate(zip(sources, manifests)):
        link = out / "patches" / str(i)
        if not link.exists():
            link.symlink_to(src / "patches", target_is_directory=True)
        elif link.resolve() != (src / "patches").resolve():
            raise ValueError(f"{link}: exists and is not {src / 'patches'}; use another output folder")
        style = (m.get("build") or {}).get("style")
        for p in m["patches"]:
            rel = Path(p["file"]).relative_to("patches")
            patches.append({**p, "file": f"patches/{i}/{rel}", "room": f"{i}/{p.get('room', '')}",
                            "source": str(src), "style": p.get("style", style)})
        rooms += [{**r, "room": f"{i}/{r['room']}"} for r in m.get("rooms", [])]
    build = dict(manifests[0].get("build") or {})
    build["style"] = "+".join(sorted({str((m.get("build") or {}).get("style")) for m in manifests}))
    build["merged_from"] = [str(s) for s in sources]
    manifest = {"format_version": FORMAT_VERSION, **{k: manifests[0].get(k) for k in keys}, "build": build,
                "rooms": rooms, "counts": {s: sum(1 for q in patches if q["split"] == s) for s in ("train", "val", "test")},
                "skipped": [], "patches": patches}
    _write_json_atomic(out / "dataset.json", manifest)
    return manifest


def subset_dataset(src, out, train_rooms: int) -> dict:
    """A patch dataset ``out`` with the val and test patches of ``src`` and the train patches of its first
    ``train_rooms`` train rooms (in the manifest's room order): the data of a learning curve over rooms.
    ``out/patches`` links to ``src/patches``; nothing is copied. Returns the manifest."""
    src, out = Path(src).resolve(), Path(out)
    manifest = json.loads((src / "dataset.json").read_text())
    rooms = list(dict.fromkeys(p.get("room") for p in manifest["patches"] if p["split"] == "train"))
    if train_rooms > len(rooms):
        raise ValueError(f"{src / 'dataset.json'}: {train_rooms} train rooms asked, it has {len(rooms)}")
    keep = set(rooms[:train_rooms])
    patches = [p for p in manifest["patches"] if p["split"] != "train" or p.get("room") in keep]
    out.mkdir(parents=True, exist_ok=True)
    link = out / "patches"
    if not link.exists():
        link.symlink_to(src / "patches", target_is_directory=True)
    elif link.resolve() != (src / "patches").resolve():
        raise ValueError(f"{link}: exists and is not {src / 'patches'}; use another output folder")
    rooms_kept = [r for r in manifest.get("rooms", []) if r.get("split") != "train" or r.get("room") in keep]
    sub = {**manifest, "patches": patches, "rooms": rooms_kept, "subset_of": str(src), "train_rooms": sorted(keep),
           "counts": {s: sum(1 for q in patches if q["split"] == s) for s in ("train", "val", "test")}}
    _write_json_atomic(out / "dataset.json", sub)
    return sub
