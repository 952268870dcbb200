"""Sionna RT ray tracing of a monostatic radar in a room, one pose per solver call.

The room's meshes go into one Sionna scene (one object per material group, ITU materials at the radar's
centre frequency). One isotropic, vertically polarised TX and RX sit together at the radar centre and are
moved in place between calls, so nothing recompiles. Tracing with isotropic antennas makes the traced
paths independent of the radar's orientation: the patch pattern and the per-antenna phase centres are
applied afterwards by ``sim.fmcw`` from each path's geometry, which is also what lets paths traced at a
keyframe be carried to the frames around it.

Defaults (benchmarks/bench_sim.py checks convergence on the built-in small office): max_depth 2 (a third
bounce adds ~4 % of the returned power; but a return from behind a stud wall needs five interactions, two
refractions each way and the reflection, so at depth 2 the solver finds no refracted path at all: those
returns come from ``sim.hidden``, whose image returns equal Sionna's depth-5 paths), 2e4 rays per pose (the returned diffuse power is within 1 % of
that at 2e5 rays; more rays give more, weaker diffuse paths, i.e. a denser but not stronger speckle, at
a cost linear in rays for tracing and in paths for synthesis). With co-located TX and RX Sionna drops the line-of-sight path, which for a radar is
the desired behaviour (TX->RX leakage is modelled in ``sim.receiver``, ``Receiver.leakage``).
"""

from __future__ import annotations

import tempfile
import warnings
import weakref
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import sim  # noqa: F401  (sets DRJIT_LIBLLVM_PATH before mitsuba is imported)
from millipcd.options import NO_OPTION, option
from millipcd.ply import write_ply
from sim.fmcw import DIFFUSE, REFRACTION, SPECULAR, ReturnPaths


@dataclass(frozen=True)
class TraceOptions:
    """Path-solver settings.

    max_depth: interactions per path. rays: rays shot per pose (Sionna ``samples_per_src``).
    specular, diffuse, refraction: which interactions the solver considers (which paths a scan keeps is
    ``sim.simulate.SimConfig.paths``, the one path selector).
    multibounce_diffuse: about how many of the paths with a diffuse interaction and more than one bounce to
    keep (``thin_multibounce_diffuse``; None: all). Rough rooms give thousands of them per pose carrying a few
    per cent of the power (2049 paths, 2.2 % in the small office), and synthesis costs per path.
    """

    max_depth: int = field(default=2, metadata=option("interactions per path", lo=1))
    rays: int = field(default=20_000, metadata=option("rays per traced pose", lo=1))
    specular: bool = field(default=True, metadata=NO_OPTION)
    diffuse: bool = field(default=True, metadata=NO_OPTION)
    refraction: bool = field(default=True, metadata=NO_OPTION)
    multibounce_diffuse: int | None = field(default=300, metadata=NO_OPTION)

    def __post_init__(self):
        if self.multibounce_diffuse is not None and self.multibounce_diffuse < 0:
            raise ValueError(f"TraceOptions.multibounce_diffuse must be >= 0 or None (got {self.multibounce_diffuse})")
        if self.max_depth < 1 or self.rays < 1:
            raise ValueError(f"TraceOptions needs max_depth >= 1 and rays >= 1 (got {self.max_depth}, {self.rays})")


def sionna_versions() -> dict[str, str]:
    from sim.device import set_mitsuba_variant

    set_mitsuba_variant()
    import drjit
    import mitsuba
    import sionna.rt

    return {"sionna-rt": getattr(sionna.rt, "__version__", "?"), "mitsuba": mitsuba.__version__,
            "drjit": drjit.__version__, "mitsuba_variant": mitsuba.variant()}


# Every RoomTracer alive in this process: a second live scene slows every trace of the first ~2x (figures in
# docs/performance.md; our reading: Dr.Jit records Mitsuba's virtual calls over the shapes of all live scenes).
_LIVE: "weakref.WeakSet[RoomTracer]" = weakref.WeakSet()


class SlowTraceWarning(RuntimeWarning):
    """Another ``RoomTracer`` is alive in this process, which slows the traces of both."""


class RoomTracer:
    """A room (``scenes.Room``: read from a scene folder, or built in memory) loaded into Sionna RT with a monostatic radar that can be moved and traced.

    >>> tracer = RoomTracer(room, frequency=radar.center_frequency)
    >>> paths = tracer.trace(position)     # ReturnPaths in the world frame

    Keep one alive at a time where speed matters: while another scene is alive every trace is ~2x slower
    (a ``SlowTraceWarning`` says so); ``del`` the old tracer (and what holds it, e.g. ``HiddenScatterers``).
    """

    def __init__(self, room, frequency: float, options: TraceOptions = TraceOptions()):
        from sim.device import set_mitsuba_variant

        if len(_LIVE):
            warnings.warn(f"{len(_LIVE)} other RoomTracer(s) alive in this process: every trace of each is about "
                          "2x slower until they are freed (del them and what holds them)", SlowTraceWarning,
                          stacklevel=2)

        set_mitsuba_variant()
        import mitsuba as mi
        import sionna.rt as rt

        self._mi = mi
        self.options = options
        self.scene = rt.Scene()
        self.scene.frequency = float(frequency)
        mesh_files = room.mesh_files
        if mesh_files is None:   # a room only in memory: Sionna reads meshes from files
            self._mesh_dir = tempfile.TemporaryDirectory(prefix="millipcd-room-")
            mesh_files = {}
            for group, mesh in room.meshes.items():
                mesh_files[group] = Path(self._mesh_dir.name) / f"{group}.ply"
                write_ply(mesh_files[group], mesh.vertices, faces=mesh.faces)
        objects = []
        for group, path in mesh_files.items():
            m = room.materials[group]
            # S from the material's roughness at this frequency, and its scattering lobe (scenes.materials)
            mat = rt.ITURadioMaterial(name=f"mat-{group}", itu_type=m.itu, thickness=m.thickness_m,
                                      scattering_coefficient=m.scattering_at(float(frequency)), **m.pattern_kwargs())
            objects.append(rt.SceneObject(fname=str(path), name=f"obj-{group}", radio_material=mat))
        self.scene.edit(add=objects)
        self.scene.tx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
        self.scene.rx_array = self.scene.tx_array
        self._tx = rt.Transmitter("radar-tx", position=mi.Point3f(0, 0, 0))
        self._rx = rt.Receiver("radar-rx", position=mi.Point3f(0, 0, 0))
        self.scene.add(self._tx)
        self.scene.add(self._rx)
        self.solver = rt.PathSolver(deterministic=True)   # same seed -> same paths (resume)
        _LIVE.add(self)

    def trace(self, position, seed: int = 0) -> ReturnPaths:
        """Returns seen from ``position`` (float [3], world [m]); ``seed`` drives the solver's sampling."""
        import drjit as dr

        mi = self._mi
        o = self.options
        p = np.asarray(position, dtype=np.float64).reshape(3)
        # opaque: a literal position would be compiled into a new kernel at every pose
        position = dr.opaque(mi.Point3f, [float(x) for x in p])
        self._tx.position = position
        self._rx.position = position
        import sionna.rt.path_solvers.path_solver as path_solver

        # The solver ends by building a sionna.rt.Paths: tensors whose index arithmetic has the path count as a
        # literal, so Dr.Jit compiled ~8 new LLVM kernels at every trace (path counts differ from pose to pose),
        # more CPU than the trace itself. Its PathsBuffer has the same data: read that (``_SolverBuffer``). The
        # swap is module-wide for the call: Sionna runs on this one thread (see sim.simulate).
        built = path_solver.Paths
        path_solver.Paths = _SolverBuffer
        try:
            buf = self.solver(self.scene, max_depth=o.max_depth, samples_per_src=o.rays,
                              max_num_paths_per_src=max(o.rays, 10_000), los=False,
                              specular_reflection=o.specular, diffuse_reflection=o.diffuse,
                              refraction=o.refraction, synthetic_array=True, seed=int(seed))
        finally:
            path_solver.Paths = built
        out = buffer_return_paths(buf.buffer, p)
        if o.multibounce_diffuse is not None:
            out = thin_multibounce_diffuse(out, o.multibounce_diffuse, seed)
        return out


def thin_multibounce_diffuse(paths: ReturnPaths, budget: int, seed: int = 0) -> ReturnPaths:
    """Keep about ``budget`` of the ``paths`` that have a diffuse interaction and more than one bounce: path
    i with probability q_i = min(1, c |a_i|) (c such that the q_i sum to ``budget``), its amplitude scaled by
    1 / sqrt(q_i), which keeps the expected power and keeps the strong ones; the draw is fixed by ``seed``.
    Every other path is kept as it is."""
    m = ((paths.kind & DIFFUSE) > 0) & (paths.depth > 1)
    idx = np.flatnonzero(m)
    if len(idx) <= budget:
        return paths
    mag = np.abs(paths.a[idx]).astype(np.float64)
    if budget == 0 or not np.any(mag > 0):
        return paths.select(~m)
    lo, hi = 0.0, budget / mag[mag > 0].min()
    for _ in range(60):
        c = 0.5 * (lo + hi)
        lo, hi = (c, hi) if np.minimum(1.0, c * mag).sum() < budget else (lo, c)
    q = np.minimum(1.0, hi * mag)
    kept = np.random.default_rng([int(seed), 0x7415]).random(len(idx)) < q
    a = paths.a.copy()
    a[idx[kept]] = (a[idx[kept]] / np.sqrt(q[kept])).astype(a.dtype)
    keep = ~m
    keep[idx[kept]] = True
    return ReturnPaths(a, paths.tau, paths.origin, paths.first, paths.last, paths.first_slides, paths.last_slides,
                       paths.kind, paths.depth).select(keep)


class _SolverBuffer:
    """Takes the place of ``sionna.rt.Paths`` at the end of ``PathSolver.__call__`` (same arguments) and only
    keeps the solver's ``PathsBuffer`` (``buffer``), for ``buffer_return_paths``."""

    def __init__(self, scene, src_positions, tgt_positions, tx_velocities, rx_velocities, synthetic_array,
                 paths_buffer, *antenna_positions):
        self.buffer = paths_buffer


def buffer_return_paths(buf, origin) -> ReturnPaths:
    """``ReturnPaths`` from the ``PathsBuffer`` of a trace with one TX, one RX and single antennas: the values
    and the order of ``to_return_paths`` of the ``Paths`` Sionna would build from it (``tests/sim/test_raytrace.py``
    compares the two bitwise). Sionna puts buffer entry i at tensor index ``path_ind[i]``, the count of earlier
    paths of its (source, target) pair (``dr.scatter_inc``); its synthetic-array phase of a single antenna at the
    array centre is exp(0) = 1, which leaves ``a`` unchanged."""
    import drjit as dr
    import mitsuba as mi

    n = int(buf.buffer_size)
    if n == 0:
        return ReturnPaths.point_scatterers(np.zeros((0, 3)), [], origin)
    path_ind = dr.scatter_inc(dr.zeros(mi.UInt, 1), buf.target_indices + buf.source_indices)
    a_buf = buf.a[0][0]
    re, im, tau_b = dr.real(a_buf), dr.imag(a_buf), buf.tau
    inter_b, vx, vy, vz = (t.array for t in (buf.interaction_types, buf.vertices_x, buf.vertices_y, buf.vertices_z))
    dr.eval(path_ind, re, im, tau_b, inter_b, vx, vy, vz)
    order = np.empty(n, np.int64)
    order[np.asarray(path_ind)] = np.arange(n)                  # buffer entry at each tensor index
    a = (np.asarray(re) + 1j * np.asarray(im))[order]
    tau = np.asarray(tau_b, dtype=np.float64)[order]
    depth_dim = np.asarray(inter_b).size // n
    inter = np.asarray(inter_b).reshape(n, depth_dim)[order].T           # [D, P]
    verts = np.stack([np.asarray(v, dtype=np.float64).reshape(n, depth_dim)[order].T for v in (vx, vy, vz)], -1)
    return _return_paths(a, tau, np.ones(n, bool), inter, verts, origin)


def to_return_paths(paths, origin) -> ReturnPaths:
    """Convert a Sionna ``Paths`` of one TX and one RX (single antennas) to ``ReturnPaths``."""
    a = (np.asarray(paths.a[0]) + 1j * np.asarray(paths.a[1])).reshape(-1)
    if a.size == 0:
        return ReturnPaths.point_scatterers(np.zeros((0, 3)), [], origin)
    tau = np.asarray(paths.tau, dtype=np.float64).reshape(-1)
    valid = np.asarray(paths.valid).reshape(-1).astype(bool)
    inter = np.asarray(paths.interactions).reshape(-1, a.size)           # [D, P]
    verts = np.asarray(paths.vertices, dtype=np.float64).reshape(inter.shape[0], a.size, 3)
    return _return_paths(a, tau, valid, inter, verts, origin)


def _return_paths(a, tau, valid, inter, verts, origin) -> ReturnPaths:
    """ReturnPaths of traced paths: a complex [P], tau float64 [P] [s], valid bool [P], inter int [D, P]
    (interaction types by depth), verts float64 [D, P, 3] [m]."""
    depth = (inter != 0).sum(0)
    anchor = (inter != 0) & (inter != REFRACTION)                         # refraction does not bend the ray
    ok = valid & (depth > 0) & anchor.any(0) & (tau > 0) & np.isfinite(tau)
    kind = np.bitwise_or.reduce(inter, axis=0).astype(np.uint8)
    idx = np.flatnonzero(ok)
    a_idx = anchor[:, idx]
    i_first = np.argmax(a_idx, axis=0)
    i_last = a_idx.shape[0] - 1 - np.argmax(a_idx[::-1], axis=0)
    first = verts[i_first, idx]
    last = verts[i_last, idx]
    return ReturnPaths(a=a[idx].astype(np.complex64), tau=tau[idx], origin=np.asarray(origin, float),
                       first=first, last=last,
                       first_slides=inter[i_first, idx] == SPECULAR, last_slides=inter[i_last, idx] == SPECULAR,
                       kind=kind[idx], depth=depth[idx].astype(np.int8))


def _ray_hits(tracer: "RoomTracer", origins, directions, tmax):
    """First hits of rays (float [M, 3] each) up to ``tmax`` [M]: (t float64 [M] (inf: none), shape ids [M])."""
    import drjit as dr
    mi = tracer._mi
    o = np.asarray(origins, np.float32)
    d = np.asarray(directions, np.float32)
    ray = mi.Ray3f(mi.Point3f(o[:, 0], o[:, 1], o[:, 2]), mi.Vector3f(d[:, 0], d[:, 1], d[:, 2]))
    ray.maxt = mi.Float(np.asarray(tmax, np.float32))
    si = tracer.scene.mi_scene.ray_intersect(ray)
    t = np.asarray(si.t, dtype=np.float64)
    valid = np.asarray(si.is_valid())
    ids = np.asarray(dr.reinterpret_array(mi.UInt32, si.shape))          # shape pointer ids
    t[~valid] = np.inf
    return t, ids

