"""The FMI 3.0 co-simulation variant of our plant (``fomuav fmu build --fmi 3``): fmpy validates it
with 0 problems, and it is the FMI 2.0 FMU bit for bit (a thin layer over the same C code):
over a 60 s closed loop of Example 1 and through a state save/restore."""

import numpy as np
import pytest
from fomuav_link.fmu.plant import FMUPlant

from fomuav_link.cli import main
from fomuav_link.scenario import apply_overrides, load_scenario
from fomuav_link.sim import simulate


@pytest.fixture(scope="module")
def fmi3_fmu(fmu_dir):
    out = fmu_dir / "FractionalUAVPlant3.fmu"
    assert main(["fmu", "build", "--fmi", "3", "--out", str(out)]) == 0
    return out


def test_fmpy_validates_the_fmi3_fmu_with_no_problem(fmi3_fmu, capsys):
    assert main(["fmu", "validate", str(fmi3_fmu)]) == 0
    assert capsys.readouterr().out.strip().endswith(": 0 problem(s)")
    import fmpy

    md = fmpy.read_model_description(str(fmi3_fmu))
    assert md.fmiVersion == "3.0" and md.coSimulation.canSerializeFMUstate


class _Both:
    """The FMI 2.0 and FMI 3.0 plants stepped together in one closed loop: every output compared
    bit for bit at every step, the FMI 3.0 one fed back."""

    def __init__(self, p2, p3):
        self.p2, self.p3, self.steps = p2, p3, 0

    def _same(self, a, b):
        for name in ("x", "v", "m_true", "u_applied", "saturated"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (name, a.k)
        return b

    def reset(self):
        return self._same(self.p2.reset(), self.p3.reset())

    def step(self, u_c, k):
        self.steps += 1
        return self._same(self.p2.step(u_c, k), self.p3.step(u_c, k))


@pytest.mark.slow
def test_fmi3_is_bit_identical_to_fmi2_over_a_60_s_closed_loop(fractional_fmu, fmi3_fmu):
    sc = load_scenario("example1")  # 60 s, 4 followers
    with FMUPlant(fractional_fmu, sc) as p2, FMUPlant(fmi3_fmu, sc) as p3:
        both = _Both(p2, p3)
        res = simulate(sc, plant=both)
    assert res.status.value == "completed" and res.t[-1] == 60.0 and both.steps == 6000
    assert np.ptp(res.x[:, :, 0]) > 1.0  # the swarm moved


def test_fmi3_state_save_and_restore(fmi3_fmu):
    sc = apply_overrides(load_scenario("example2"), duration=1.0)
    u = np.tile([1.0, -1.0, 24.0], (2, 1))
    with FMUPlant(fmi3_fmu, sc, [0, 3]) as p:
        p.reset()
        for k in range(20):
            p.step(u, k)
        snap = p.get_state()
        a = [p.step(u, k).x for k in range(20, 30)]
        p.set_state(snap)
        b = [p.step(u, k).x for k in range(20, 30)]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
