"""Every type mask MAVSDK sends (PX4-NOTES section 4) decodes to what the autopilot should track;
PX4's invalid ones are refused with a reason; force and acceleration-only keep the direct path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fomuav_link.sitl.setpoints import SetpointDecoder
from fomuav_link.sitl.telemetry import global_position
from pymavlink.dialects.v20 import common as mavlink2

MAV = mavlink2.MAVLink(None, 255, 190)
DEC = SetpointDecoder(1.5, 9.81, 45.0)
HOME = (47.0, 8.0, 400.0)


def _local(mask: int, frame: int = 1, pos=(1.0, 2.0, -3.0), vel=(0.5, -0.5, 0.25), acc=(0.1, 0.2, 0.3)):
    return MAV.set_position_target_local_ned_encode(0, 1, 1, frame, mask, *pos, *vel, *acc, 0.0, 0.0)


def _nan(a) -> list[bool]:
    return [math.isnan(c) for c in a]


@pytest.mark.parametrize(
    "mask, pos, vel, acc",
    [
        (2552, [False] * 3, [True] * 3, [True] * 3),  # set_position_ned
        (2503, [True] * 3, [False] * 3, [True] * 3),  # set_velocity_ned
        (2496, [False] * 3, [False] * 3, [True] * 3),  # position + velocity
        (2048, [False] * 3, [False] * 3, [False] * 3),  # position + velocity + acceleration
        (2552 | 4, [False, False, True], [True] * 3, [True] * 3),  # z unused: that axis stays
    ],
)
def test_mavsdk_masks_become_tracking_setpoints_in_neu(mask, pos, vel, acc):
    assert not DEC.is_direct(_local(mask))
    sp, why = DEC.tracking(_local(mask))
    assert why is None
    assert (_nan(sp.position), _nan(sp.velocity), _nan(sp.acceleration)) == (pos, vel, acc)
    if not pos[0]:
        assert sp.position[:2].tolist() == [1.0, 2.0] and (pos[2] or sp.position[2] == 3.0)  # NED -> NEU
    if not vel[2]:
        assert sp.velocity[2] == -0.25


def test_body_ned_ignores_position_and_a_global_setpoint_lands_at_its_local_point():
    sp, _ = DEC.tracking(_local(2496, frame=8))
    assert all(_nan(sp.position)) and sp.velocity.tolist() == [0.5, -0.5, -0.25]
    x = np.array([12.0, -7.0, 5.0])
    lat, lon, alt, rel, *_ = global_position(x, np.zeros(3), HOME)
    for frame, z in ((6, rel / 1000.0), (5, alt / 1000.0)):  # relative and AMSL altitude
        msg = MAV.set_position_target_global_int_encode(0, 1, 1, frame, 2552, lat, lon, z, 0, 0, 0, 0, 0, 0, 0, 0)
        sp, why = DEC.tracking(msg, HOME)
        assert why is None
        np.testing.assert_allclose(sp.position, x, atol=0.02)  # degE7 and mm rounding


@pytest.mark.parametrize(
    "msg, reason",
    [
        (_local(0xFFF ^ 1024), "unsupported_mask"),  # yaw only: PX4 calls it invalid
        (_local(2552, frame=7), "bad_frame"),
        (_local(2552, pos=(math.inf, 0.0, 0.0)), "non_finite"),
        (_local(2552, pos=(math.nan,) * 3), "non_finite"),  # nothing left to track
        (_local(2552, pos=(2e6, 0.0, 0.0)), "out_of_range"),
        (_local(2503, vel=(0.0, 150.0, 0.0)), "out_of_range"),
    ],
)
def test_invalid_setpoints_are_refused_with_a_reason(msg, reason):
    assert DEC.tracking(msg) == (None, reason)


def test_force_and_acceleration_only_stay_direct():
    assert DEC.is_direct(_local(512 | 63 | 3072)) and DEC.is_direct(_local(3135))  # force; MAVSDK acceleration
    u, why = DEC.position_target(_local(3135))
    assert why is None and u.tolist() == pytest.approx([1.5 * 0.1, 1.5 * 0.2, 1.5 * (9.81 - 0.3)])
