"""What Sionna's path solver leaves out at the default depth: returns from behind walls, and coherent diffuse scatter.

Sionna connects a diffuse scatter point to the receiver only when the receiver is directly visible from
it, and a return from behind a stud wall needs refraction at each of its two faces both ways plus the
reflection: five interactions, far beyond the default ``max_depth`` 2 (zero refracted paths are found
there). Real 60 GHz radars do see through drywall (the paper's Section 3.2). This module adds, per radar
position (``HiddenScatterers``):

- Image returns (``image_paths``): the specular return of every planar face hidden behind non-metal
  surfaces, at normal incidence (monostatic), with Sionna's slab reflection coefficient of the face and
  Sionna's slab transmission coefficient T of every face crossed, both ways. Equal to the path Sionna finds
  at ``max_depth`` 5 (tests: visible face against Sionna's specular path; a steel face behind a stud wall
  against Sionna at depth 5 and the ITU-R P.2040 closed form |T|^4). Both ends slide (specular). Kind
  SPECULAR | REFRACTION | THROUGH_WALL.
- Diffuse scatter from world-fixed points (``paths``): scatter points are sampled once on every surface
  of the room (``spacing`` apart, each standing for an area dA) with their material group; candidates are
  points within ``max_range`` in the front hemisphere; one Mitsuba ray per candidate, repeated past each
  hit, finds the surfaces between radar and point. Points behind only non-metal surfaces (at most
  ``max_crossings``; subsampled to about ``max_points``) are hidden scatter (kind DIFFUSE | REFRACTION |
  THROUGH_WALL); with ``include_visible`` the points the radar sees directly (subsampled to about
  ``max_visible_points``, kind DIFFUSE) stand in for Sionna's single-bounce diffuse paths
  (``SimConfig.diffuse = "fixed"``), so the speckle evolves with the radar's motion instead of being
  redrawn at every trace. Amplitude: the radar equation |a| = lambda sqrt(sigma) / ((4 pi)^1.5 R^2) of a
  patch, sigma = 4 pi S^2 |R|^2 f_s cos(theta) dA (S the scattering coefficient, R the slab reflection
  coefficient of its material at normal incidence, f_s the material's scattering pattern back towards the
  radar, as Sionna's diffuse model; Lambertian f_s = cos(theta) / pi gives 4 S^2 |R|^2 cos^2(theta) dA), times the
  two-way transmission T^2 of every surface crossed, and a fixed random phase per point (roughness). With
  ``incidence_roughness`` (``SimConfig``'s default) S^2 is the Rayleigh share of the point's incidence,
  1 - exp(-(4 pi sigma cos(theta) / lambda)^2) for the material's rms height sigma (the same Kirchhoff factor
  ``scenes.materials`` maps to S at normal incidence): a surface is as rough as its height along the ray, so
  a floor seen at grazing incidence scatters less back than Sionna's fixed S gives (a concrete floor 1.25-2.75 m
  from a radar 0.65 m above it, 59-76 deg incidence: 1.1-5.6 dB less; docs/simulator_realism.md, "Grazing
  incidence"). Sionna's own diffuse paths keep the fixed S.

``tests/sim/test_hidden.py`` checks the diffuse amplitude against Sionna's own diffuse scatter on a
visible wall, the image returns against Sionna's specular paths, and that a metal cabinet behind
plasterboard returns at its true range.
"""

from __future__ import annotations

import numpy as np
import trimesh

from millipcd.radar import C
from sim.fmcw import DIFFUSE, REFRACTION, SPECULAR, THROUGH_WALL, ReturnPaths
from sim.slab import slab_coefficients

class HiddenScatterers:
    """Scatter points on every surface of a room, and the returns of those hidden from a radar position."""

    def __init__(self, room, tracer, spacing: float = 0.05, seed: int = 0, max_range: float = 10.0,
                 max_crossings: int = 4, max_points: int = 500, min_relative_amplitude: float = 1e-3,
                 max_visible_points: int = 600, incidence_roughness: bool = False):
        import drjit as dr

        self.tracer, self.max_range, self.max_crossings, self.max_points = tracer, max_range, max_crossings, max_points
        self.min_relative_amplitude, self.max_visible_points = min_relative_amplitude, max_visible_points
        f = tracer.scene.frequency
        self.frequency = float(f[0] if hasattr(f, "__len__") else f)
        self.wavelength = C / self.frequency
        rng = np.random.default_rng([seed, 0x41DDE2])
        groups = list(room.meshes)
        pts, nrm, grp, area = [], [], [], []
        for gi, g in enumerate(groups):
            mesh = room.meshes[g]
            count = int(np.ceil(mesh.area / spacing ** 2))
            if count == 0:
                continue
            p, face = trimesh.sample.sample_surface(mesh, count, seed=int(rng.integers(2 ** 31)))
            pts.append(p)
            nrm.append(mesh.face_normals[face])
            grp.append(np.full(count, gi))
            area.append(np.full(count, mesh.area / count))
        self.points = np.concatenate(pts)                       # float64 [M, 3] [m]
        self.normals = np.concatenate(nrm)                      # float64 [M, 3]
        self.group = np.concatenate(grp)                        # int [M] index into groups
        self.area = np.concatenate(area)                        # float64 [M] [m^2]
        self.phase = rng.uniform(0, 2 * np.pi, len(self.points))    # roughness phase of each point
        self.keep_u = rng.uniform(0, 1, len(self.points))           # fixed draw for the subsampling below
        mats = [room.materials[g] for g in groups]
        self._room_meshes = [room.meshes[g] for g in groups]
        self._faces = None                                      # planar-face table of image_paths, lazily
        # the specular reflection coefficient Sionna applies: slab, normal incidence (monostatic), reduced
        # by sqrt(1 - S^2) for roughness
        slabs = [slab_coefficients(m.itu, m.thickness_m, self.frequency) for m in mats]
        self.specular_gamma = np.array([s[0] * np.sqrt(1 - m.scattering_at(self.frequency) ** 2)
                                        for s, m in zip(slabs, mats)])
        # Lambertian sigma with the slab's reflection coefficient, as Sionna's diffuse model uses (multiple
        # reflections inside a 12.5 mm board: |R_slab| = 1.29 |Gamma_half-space| for plasterboard at 62 GHz)
        self.gamma = np.array([abs(s[0]) for s in slabs])
        # one-face transmission as Sionna applies it (slab, normal incidence; phase as Sionna's)
        self.transmission = np.array([s[2] for s in slabs])
        self.scattering = np.array([m.scattering_at(self.frequency) for m in mats])
        # rms height of each group [m] (from S where a group has none: S^2 = 1 - exp(-(4 pi sigma / lambda)^2))
        self.roughness = np.array([m.roughness_m if m.roughness_m is not None else
                                   self.wavelength / (4 * np.pi) * np.sqrt(-np.log(max(1e-12, 1 - s * s)))
                                   for m, s in zip(mats, self.scattering)])
        self.incidence_roughness = incidence_roughness
        self._lobes = [m.monostatic for m in mats]              # f_s back towards the radar [1/sr]
        self.opaque = np.array([m.itu == "metal" for m in mats])
        # Mitsuba shape pointer -> group index, to know what a ray crossed
        self._shape_group = {}
        mi = tracer._mi
        for s in tracer.scene.mi_scene.shapes():
            name = s.id()
            for gi, g in enumerate(groups):
                if name.endswith(f"obj-{g}") or name == f"obj-{g}":
                    self._shape_group[int(np.asarray(dr.reinterpret_array(mi.UInt, mi.ShapePtr(s)))[0])] = gi

    def _lookup(self, ids) -> np.ndarray:
        """Group index (int [M], -1 unknown) of Mitsuba shape ids."""
        keys = np.array(list(self._shape_group), dtype=np.int64)
        vals = np.array(list(self._shape_group.values()), dtype=np.int64)
        ids = np.asarray(ids, dtype=np.int64)
        out = np.full(len(ids), -1)
        for k, v in zip(keys, vals):
            out[ids == k] = v
        return out

    def crossings(self, origin, points, eps: float = 0.01):
        """Surfaces between ``origin`` [3] and ``points`` [M, 3]: (count int [M], transmission complex [M],
        blocked bool [M] (an opaque surface or more than ``max_crossings``))."""
        from sim.raytrace import _ray_hits

        o = np.asarray(origin, np.float64)
        d = points - o
        dist = np.linalg.norm(d, axis=1)
        u = d / np.maximum(dist, 1e-9)[:, None]
        count = np.zeros(len(points), int)
        trans = np.ones(len(points), complex)
        blocked = np.zeros(len(points), bool)
        start = np.zeros(len(points))
        active = np.arange(len(points))
        for _ in range(self.max_crossings + 1):
            if len(active) == 0:
                break
            t, ids = _ray_hits(self.tracer, o + start[active, None] * u[active], u[active],
                               np.maximum(dist[active] - start[active] - eps, 1e-4))
            hit = np.isfinite(t)
            idx, t, ids = active[hit], t[hit], ids[hit]
            g = self._lookup(ids)
            known = g >= 0
            count[idx] += 1
            trans[idx[known]] *= self.transmission[g[known]] ** 2
            blocked[idx[known]] |= self.opaque[g[known]]
            start[idx] += t + 1e-4
            active = idx[~blocked[idx]]
        blocked |= count > self.max_crossings
        return count, trans, blocked

    def paths(self, world_T_radar, include_visible: bool = False) -> ReturnPaths:
        """Returns of the scatter points hidden from a radar at ``world_T_radar`` (float64 [4, 4]).

        ``include_visible`` also returns the points the radar sees directly (kind DIFFUSE, subsampled to about
        ``max_visible_points`` on their own): world-fixed diffuse scatter that stands in for Sionna's
        single-bounce diffuse paths (``SimConfig.diffuse = "fixed"``), and checks this model's amplitude
        against Sionna's. Hidden points have kind DIFFUSE | REFRACTION | THROUGH_WALL."""
        T = np.asarray(world_T_radar, np.float64)
        o, boresight = T[:3, 3], T[:3, 0]
        empty = ReturnPaths.point_scatterers(np.zeros((0, 3)), [], o)
        d = self.points - o
        r = np.linalg.norm(d, axis=1)
        cand = np.flatnonzero((r < self.max_range) & (r > 0.05) & (d @ boresight > 0))
        if len(cand) == 0:
            return empty
        count, trans, blocked = self.crossings(o, self.points[cand])
        keep_m = ((count > 0) | include_visible) & ~blocked
        idx = cand[keep_m]
        if len(idx) == 0:
            return empty
        hidden = count[keep_m] > 0
        r_i = r[idx]
        cos = np.abs(np.einsum("ij,ij->i", self.normals[idx], d[idx])) / r_i
        g = self.group[idx]
        lobe = np.empty_like(cos)
        for gi in np.unique(g):
            lobe[g == gi] = self._lobes[gi](cos[g == gi])
        s2 = self.scattering_sq(g, cos)
        sigma = 4 * np.pi * s2 * self.gamma[g] ** 2 * lobe * cos * self.area[idx]
        amp = self.wavelength * np.sqrt(sigma) / ((4 * np.pi) ** 1.5 * r_i ** 2) * trans[keep_m] \
            * np.exp(1j * self.phase[idx])
        crossed = np.zeros(len(self.points), int)
        crossed[idx] = count[keep_m]
        parts = []
        for mask, budget, kind in ((hidden, self.max_points, DIFFUSE | REFRACTION | THROUGH_WALL),
                                   (~hidden, self.max_visible_points, DIFFUSE)):
            if mask.any():
                i, a = self._subsample(idx[mask], amp[mask], budget)
                p = ReturnPaths.point_scatterers(self.points[i], a, o)
                p.kind[:] = kind
                p.depth[:] = 1 + 2 * crossed[i]          # each surface crossed both ways, and the scatter
                parts.append(p)
        return ReturnPaths.concat(parts, o) if parts else empty

    def scattering_sq(self, group, cos_theta) -> np.ndarray:
        """S^2 [M] of points of ``group`` (int [M]) seen at incidence cos(theta) (float [M]): the material's S^2
        (Sionna's, fixed), or with ``incidence_roughness`` the Rayleigh share 1 - exp(-(4 pi sigma cos(theta) /
        lambda)^2) of the group's rms height sigma: a surface is judged by its height along the ray, so at
        grazing incidence it is smoother and scatters less of the power back."""
        if not self.incidence_roughness:
            return self.scattering[group] ** 2
        g = (4 * np.pi * self.roughness[group] * np.asarray(cos_theta) / self.wavelength) ** 2
        return -np.expm1(-g)

    def _subsample(self, idx, amp, budget):
        """Keep at most ~``budget`` points (synthesis cost is linear in paths): drop the negligible ones
        (behind concrete T^2 ~ 1e-17), then keep point i with probability q_i = min(1, c |a_i|) and scale it
        by 1/sqrt(q_i), which keeps the expected power and lets weak-but-many surfaces (a cabinet behind a
        wall) survive next to strong-but-few ones. u_i is fixed per point, so the same points survive from
        one keyframe to the next."""
        mag = np.abs(amp)
        ok = mag >= self.min_relative_amplitude * mag.max()
        idx, amp, mag = idx[ok], amp[ok], mag[ok]
        if len(idx) > budget:
            lo, hi = 0.0, budget / mag.min()
            for _ in range(50):
                c = 0.5 * (lo + hi)
                lo, hi = (c, hi) if np.minimum(1.0, c * mag).sum() < budget else (lo, c)
            q = np.minimum(1.0, hi * mag)
            kept = self.keep_u[idx] < q
            idx, amp = idx[kept], amp[kept] / np.sqrt(q[kept])
        return idx, amp

    def _face_table(self):
        """Triangles of every planar face: (v0, e1, e2, unit normal [F, 3], face id [F], face area [F],
        group [F]); a face is a set of adjacent coplanar triangles (trimesh facets, or one triangle)."""
        if self._faces is None:
            cols = {k: [] for k in ("v0", "e1", "e2", "n", "fid", "area", "group")}
            next_id = 0
            for gi, mesh in enumerate(self._room_meshes):
                tri = np.asarray(mesh.triangles, np.float64)
                nf = len(tri)
                if nf == 0:
                    continue
                fid = np.full(nf, -1, np.int64)
                area = np.asarray(mesh.area_faces, np.float64).copy()
                for k, facet in enumerate(mesh.facets):
                    fid[facet] = next_id + k
                    area[facet] = mesh.facets_area[k]
                next_id += len(mesh.facets)
                single = fid < 0
                fid[single] = next_id + np.arange(single.sum())
                next_id += int(single.sum())
                for key, value in (("v0", tri[:, 0]), ("e1", tri[:, 1] - tri[:, 0]), ("e2", tri[:, 2] - tri[:, 0]),
                                   ("n", np.asarray(mesh.face_normals, np.float64)), ("fid", fid), ("area", area),
                                   ("group", np.full(nf, gi))):
                    cols[key].append(value)
            self._faces = tuple(np.concatenate(cols[k]) for k in ("v0", "e1", "e2", "n", "fid", "area", "group"))
        return self._faces

    def image_paths(self, world_T_radar, include_visible: bool = False,
                    min_transmission: float = 1e-4) -> ReturnPaths:
        """Specular (image-source) returns of the planar faces hidden behind non-metal surfaces.

        A monostatic specular return from a plane comes from the foot of the perpendicular from the radar
        (normal incidence): for every planar face whose foot point lies on the face, within ``max_range``
        and in front of the radar, a ray finds the surfaces crossed on the way (``crossings``). Faces with
        none in between are left to Sionna (``include_visible`` keeps them: used to check the amplitude
        against Sionna's specular path); faces behind metal, or behind a two-way transmission below
        ``min_transmission`` (concrete), are dropped. Amplitude (Sionna's convention, isotropic antennas):

            a = R_slab sqrt(1 - S^2) T_2way lambda / (4 pi 2 d) * min(1, 2 A / (lambda d))

        with R_slab the face material's slab reflection coefficient (as Sionna), T_2way the product of
        T^2 over the crossed surfaces, d the distance to the face, and the last factor the far-field limit
        of a face of area A (sigma = 4 pi A^2 / lambda^2) smaller than its first Fresnel zone. Both ends slide
        (specular). Kind SPECULAR | REFRACTION | THROUGH_WALL (SPECULAR only for a visible face).
        """
        T = np.asarray(world_T_radar, np.float64)
        o, boresight = T[:3, 3], T[:3, 0]
        empty = ReturnPaths.point_scatterers(np.zeros((0, 3)), [], o)
        v0, e1, e2, n, fid, area, group = self._face_table()
        s = np.einsum("ij,ij->i", o - v0, n)                    # signed distance of the radar to each plane
        d = np.abs(s)
        foot = o - s[:, None] * n
        # barycentric test: is the foot point inside its triangle?
        w = foot - v0
        d00, d01, d11 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
        d20, d21 = (w * e1).sum(1), (w * e2).sum(1)
        den = d00 * d11 - d01 * d01
        ok = den > 1e-18
        den = np.where(ok, den, 1.0)
        bv = (d11 * d20 - d01 * d21) / den
        bw = (d00 * d21 - d01 * d20) / den
        tol = 1e-9
        inside = ok & (bv >= -tol) & (bw >= -tol) & (bv + bw <= 1 + tol)
        cand = np.flatnonzero(inside & (d > 0.05) & (d < self.max_range) & ((foot - o) @ boresight > 0))
        if len(cand) == 0:
            return empty
        _, first = np.unique(fid[cand], return_index=True)      # one foot point per face (shared edges)
        cand = cand[np.sort(first)]
        count, trans, blocked = self.crossings(o, foot[cand])
        keep_m = ~blocked & ((count > 0) | include_visible) & (np.abs(trans) >= min_transmission)
        idx = cand[keep_m]
        if len(idx) == 0:
            return empty
        lam, dist = self.wavelength, d[idx]
        size = np.minimum(1.0, 2 * area[idx] / (lam * dist))
        amp = self.specular_gamma[group[idx]] * trans[keep_m] * lam / (4 * np.pi * 2 * dist) * size
        m = len(idx)
        pts = foot[idx]
        hidden = count[keep_m] > 0
        kind = np.where(hidden, SPECULAR | REFRACTION | THROUGH_WALL, SPECULAR).astype(np.uint8)
        return ReturnPaths(amp.astype(np.complex64), 2 * dist / C, o, pts, pts.copy(), np.ones(m, bool),
                           np.ones(m, bool), kind, (1 + 2 * count[keep_m]).astype(np.int8))
