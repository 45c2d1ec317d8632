"""The emulator's clocks as objects: when they step, when they failsafe, what they count."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest
from fomuav_link.sitl.clock import LockstepClock, RealtimeClock, make_clock

from fomuav_link.transport.tlog import LOCKSTEP_EPOCH_US


@dataclass
class FakeVehicle:
    armed: bool = True
    failsafe: bool = False
    pending: object | None = None
    latest_k: int = 0
    reasons: list = field(default_factory=list)

    @property
    def holds_barrier(self) -> bool:
        return self.armed and not self.failsafe

    def enter_failsafe(self, why: str) -> None:
        self.failsafe = True
        self.reasons.append(why)


def test_lockstep_steps_only_when_every_holder_has_its_setpoint():
    clock = LockstepClock(0.01, [5.0, 5.0])
    a, b = FakeVehicle(), FakeVehicle()
    clock.start(100.0)
    assert clock.wake_at(0, [a, b]) == 105.0  # the failsafe deadline of the waiting holders
    assert not clock.ready(0, [a, b], 100.001)
    a.pending = "u"
    assert not clock.ready(0, [a, b], 100.002)
    b.pending = "u"
    assert clock.wake_at(0, [a, b]) == math.inf
    assert clock.ready(0, [a, b], 100.003)
    assert clock.late_steps == clock.deadline_misses == 0


def test_lockstep_failsafes_a_silent_holder_and_then_steps_without_it():
    clock = LockstepClock(0.01, [1.0, 2.0])
    a, b = FakeVehicle(pending="u"), FakeVehicle()
    clock.start(0.0)
    assert not clock.ready(0, [a, b], 1.5)  # b's timeout is 2 s
    assert clock.ready(0, [a, b], 2.0)
    assert b.failsafe and b.reasons == ["no setpoint for 2 s"] and not a.failsafe


def test_lockstep_without_holders_runs_at_the_wall_rate():
    clock = LockstepClock(0.01, [1.0])
    v = FakeVehicle(failsafe=True)
    clock.start(10.0)
    assert clock.wake_at(0, [v]) == pytest.approx(10.01)
    assert not clock.ready(0, [v], 10.005)
    assert clock.ready(0, [v], 10.0101)
    clock.stepped(10.0101)
    assert clock.wake_at(1, [v]) == pytest.approx(10.0201)


def test_lockstep_stamps_are_the_fixed_epoch_plus_simulated_time():
    clock = LockstepClock(0.01, [1.0])
    assert clock.stamp_us(0) == LOCKSTEP_EPOCH_US
    assert clock.stamp_us(250) == LOCKSTEP_EPOCH_US + 2_500_000


def test_realtime_is_due_on_the_wall_grid_and_counts_late_steps_and_misses():
    clock = RealtimeClock(0.01, [0.5])
    v = FakeVehicle()
    clock.start(0.0)
    assert clock.wake_at(0, [v]) == pytest.approx(0.009)  # a tenth of a step early (SPIN_SHARE)
    assert not clock.ready(0, [v], 0.0091) and not clock.ready(0, [v], 0.0099)  # then polls until due
    assert clock.ready(0, [v], 0.0101)  # 0.1 ms late: on time
    assert clock.ready(1, [v], 0.0225)  # 2.5 ms late: late, not a miss
    assert (clock.late_steps, clock.deadline_misses) == (1, 0)
    assert clock.ready(2, [v], 0.0500)  # 20 ms late: a deadline miss
    assert (clock.late_steps, clock.deadline_misses) == (2, 1)


def test_realtime_failsafe_counts_simulated_time_since_the_newest_setpoint():
    clock = RealtimeClock(0.01, [0.5])
    v = FakeVehicle(latest_k=0)
    clock.start(0.0)
    assert clock.ready(49, [v], 0.5) and not v.failsafe  # 49 steps = 0.49 s of silence
    assert clock.ready(50, [v], 0.51) and v.failsafe


def test_make_clock_picks_by_kind():
    assert isinstance(make_clock("lockstep", 0.01, [1.0]), LockstepClock)
    assert isinstance(make_clock("realtime", 0.01, [1.0]), RealtimeClock)
