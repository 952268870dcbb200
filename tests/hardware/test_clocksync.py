"""Clock offset from the recordings: a stop-go handheld scan seen by a simulated radar and the phone."""

import numpy as np

from hardware.clocksync import estimate_clock_offset, radar_motion
from hardware.poses import PoseTrack, make_pose
from millipcd.radar import IWR6843ISK
from tests.hardware.motion import position, simulate


def test_offset_recovered_from_motion():
    rng = np.random.default_rng(5)
    radar = IWR6843ISK.replace(num_loops=1, num_samples=64, tx_order=(0,))
    t_phone = 100.0 + np.arange(0, 11, 1 / 30)
    track = PoseTrack(t_phone, make_pose(np.broadcast_to(np.eye(3), (len(t_phone), 3, 3)), position(t_phone - 100)))
    true_offset = -101.5                                  # radar frame 0 happened at phone time 101.5
    t_radar = np.arange(400) * radar.frame_period         # 8 s of frames
    targets = [np.array([3.0, 0.5, 1.0]), np.array([4.5, -1.0, 1.6])]
    adc = simulate(t_radar - true_offset - 100, radar, targets, rng)
    motion = radar_motion(adc)
    # still at phone time 102.0 s (radar 0.5 s), moving at 104.5 s (radar 3.0 s)
    assert motion[25] < 0.1 < motion[150]
    # the default guess (starts aligned) is -100 s, 1.5 s off
    offset, corr = estimate_clock_offset(t_radar, motion, track, wavelength=radar.wavelength)
    assert abs(offset - true_offset) < radar.frame_period, offset
    assert corr > 0.7
