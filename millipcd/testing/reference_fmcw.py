"""The frame synthesis of ``sim.fmcw.Synthesizer.clean_frame`` as first written: per-path torch steps,
delays of every (loop, TX, RX) row, beat tables by cumulative product, one batched matmul per channel.

Kept verbatim as the correctness reference of the faster ``Synthesizer.clean_frame`` (tests/sim/test_fmcw.py
compares them on random paths; benchmarks time them side by side). Use ``Synthesizer`` for real work.
"""

from __future__ import annotations

import numpy as np
import torch

from millipcd.radar import C
from sim.fmcw import ReturnPaths, Synthesizer, antenna_amplitude
from sim.receiver import hpf_response


def segment_lengths(anchor, traced_len, slides, origin, antenna):
    """Length [m] from antenna positions float64 [..., 3] to the path ends anchor [P, 3] -> float64 [..., P]."""
    q = antenna.reshape(-1, 3)
    aq = q @ anchor.T
    fixed = torch.sqrt(((anchor * anchor).sum(-1) - 2 * aq + (q * q).sum(-1, keepdim=True)).clamp_min(0))
    u = (anchor - origin) / traced_len[:, None].clamp_min(1e-9)
    sliding = traced_len + (origin @ u.T) - q @ u.T
    out = torch.where(slides, sliding, fixed)
    return out.reshape(antenna.shape[:-1] + (anchor.shape[0],))


def delays(paths: ReturnPaths, tx_world, rx_world):
    """Round-trip delays [s]: tx_world float64 [..., 3], rx_world float64 [..., 3] -> float64 [..., P]."""
    o = torch.as_tensor(paths.origin, dtype=torch.float64)
    first = torch.as_tensor(paths.first, dtype=torch.float64)
    last = torch.as_tensor(paths.last, dtype=torch.float64)
    d_first = torch.linalg.norm(first - o, dim=-1)
    d_last = torch.linalg.norm(last - o, dim=-1)
    tau = torch.as_tensor(paths.tau, dtype=torch.float64)
    middle = tau * C - d_first - d_last
    s1 = segment_lengths(first, d_first, torch.as_tensor(paths.first_slides), o, tx_world)
    s2 = segment_lengths(last, d_last, torch.as_tensor(paths.last_slides), o, rx_world)
    return (s1 + s2 + middle) / C


def _powers(cycles, count):
    """complex64 [..., count]: z^k for k < count, z = exp(j 2 pi cycles), by cumulative product."""
    ang = (2 * np.pi * cycles).to(torch.float32)
    z = torch.polar(torch.ones_like(ang), ang)
    out = torch.empty(cycles.shape + (count,), dtype=torch.complex64)
    out[..., 0] = 1.0
    if count > 1:
        out[..., 1:] = torch.cumprod(z[..., None].expand(cycles.shape + (count - 1,)), dim=-1)
    return out


def reference_clean_frame(syn: Synthesizer, paths: ReturnPaths, world_T_radar, velocity=(0.0, 0.0, 0.0)):
    """Noise-free IF, complex64 [loop, tx, rx, sample] in sqrt(W), as ``syn.clean_frame`` (same model), on
    the CPU whatever ``syn.device`` is."""
    if syn.device.type != "cpu":
        syn = Synthesizer(syn.radar, syn.fe, device="cpu")
    r = syn.radar
    L, T, R, N = r.frame_shape
    if len(paths) == 0:
        return torch.zeros((L, T, R, N), dtype=torch.complex64)
    pose = torch.as_tensor(np.asarray(world_T_radar), dtype=torch.float64)
    rot, pos = pose[:3, :3], pose[:3, 3]
    v = torch.as_tensor(np.asarray(velocity, dtype=np.float64))
    centre = pos[None, None, :] + syn.t_chirp[..., None] * v                        # [L, T, 3]
    tx_w = centre + syn.tx_local @ rot.T                                            # [L, T, 3]
    rx_w = centre[:, :, None, :] + (syn.rx_local @ rot.T)[None, None]               # [L, T, R, 3]
    tau = delays(paths, tx_w[:, :, None, :].expand(L, T, R, 3), rx_w)               # [L, T, R, P]
    mid = pos + v * float(syn.t_chirp.mean())
    first = torch.as_tensor(paths.first, dtype=torch.float64)
    last = torch.as_tensor(paths.last, dtype=torch.float64)
    o = torch.as_tensor(paths.origin, dtype=torch.float64)
    dir_first = torch.where(torch.as_tensor(paths.first_slides)[:, None], first - o, first - mid) @ rot
    dir_last = torch.where(torch.as_tensor(paths.last_slides)[:, None], last - o, last - mid) @ rot
    gain = antenna_amplitude(dir_first, syn.fe) * antenna_amplitude(dir_last, syn.fe)          # [P]
    amp = torch.as_tensor(np.conj(paths.a).astype(np.complex128)) * gain * syn.amp_scale       # [P]
    S = r.slope
    tx_m = mid + syn.tx_local @ rot.T                                               # [T, 3]
    rx_m = mid + syn.rx_local @ rot.T                                               # [R, 3]
    tau_ref = delays(paths, tx_m[:, None, :].expand(T, R, 3), rx_m[None].expand(T, R, 3))  # [T, R, P]
    t_mid = (N - 1) / (2 * r.sample_rate)
    cycles = torch.remainder(r.center_frequency * tau - 0.5 * S * tau * tau - S * tau_ref[None] * t_mid, 1.0)
    amp32 = amp.to(torch.complex64)
    phase = (2 * np.pi * cycles).to(torch.float32)
    a_lp = amp32 * torch.polar(torch.ones_like(phase), phase)                       # [L, T, R, P]
    if syn.fe.receiver.hpf:    # the IF high-pass filter (added to the first version): H at each beat S tau_ref
        a_lp = a_lp * hpf_response(S * tau_ref, r).to(torch.complex64)[None]
    n1_len = syn._n1
    cyc_per_sample = S * tau_ref / r.sample_rate                                    # [T, R, P]
    e1 = _powers(torch.remainder(cyc_per_sample, 1.0), n1_len)                      # [T, R, P, N1]
    e2 = _powers(torch.remainder(cyc_per_sample * n1_len, 1.0), N // n1_len)        # [T, R, P, N2]
    P = len(paths)
    x = a_lp.permute(1, 2, 0, 3)[:, :, :, None, :] * e1.permute(0, 1, 3, 2)[:, :, None]   # [T, R, L, N1, P]
    y = torch.bmm(x.reshape(T * R, L * n1_len, P), e2.reshape(T * R, P, -1))        # [T*R, L*N1, N2]
    y = y.reshape(T, R, L, n1_len, -1).transpose(-1, -2).reshape(T, R, L, N)       # n = N1 n2 + n1
    return y.permute(2, 0, 1, 3).contiguous()
