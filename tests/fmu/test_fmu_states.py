"""FMU states: rollback (get/set) and serialised states restored in a fresh instance, bit-identical;
the communication-step rules of doStep."""

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fomuav_link.fmu.plant import FMUPlant

from fomuav_link.errors import ConfigError, FMUError
from fomuav_link.scenario import apply_overrides, load_scenario


def _inputs(n, steps, seed=3):
    rng = np.random.default_rng(seed)
    u = rng.uniform(-3.0, 3.0, size=(steps, n, 3))
    u[..., 2] += 24.0
    return u


def _run(plant, u, k0, k1):
    xs = []
    for k in range(k0, k1):
        out = plant.step(u[k], k)
        xs.append(np.concatenate([out.x, out.v], axis=1))
    return np.array(xs)


def test_rollback_and_fresh_instance_restore_are_bit_identical(fractional_fmu):
    sc = apply_overrides(load_scenario("example2"), duration=10.0)
    ids = [2, 9]
    u = _inputs(len(ids), sc.clock.steps)
    k5 = 500  # t = 5 s
    with FMUPlant(fractional_fmu, sc, ids) as plant:
        plant.reset()
        _run(plant, u, 0, k5)
        snap = plant.get_state()
        assert snap["k"] == k5 and all(isinstance(b, bytes) and len(b) > 1000 for b in snap["fmu"])
        first = _run(plant, u, k5, 1000)
        plant.set_state(snap)
        assert plant.k == k5
        again = _run(plant, u, k5, 1000)
        with pytest.raises(ConfigError, match="plant is at step 1000"):
            plant.step(u[0], 999)
    assert np.array_equal(first, again)
    with FMUPlant(fractional_fmu, sc, ids) as fresh:  # another instance, never stepped
        fresh.reset()
        fresh.set_state(snap)
        restored = _run(fresh, u, k5, 1000)
    assert np.array_equal(first, restored)


class _Slave:
    """One raw fmpy instance with a logger that keeps the FMU's messages."""

    def __init__(self, path, tmp):
        import fmpy

        self.md = read_model_description(str(path))
        fmpy.extract(str(path), str(tmp))
        self.log = []
        self.cb = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: self.log.append(msg.decode()))
        self.cb.logger = self._logger
        self.cb.allocateMemory = defaultCallbacks.allocateMemory
        self.cb.freeMemory = defaultCallbacks.freeMemory
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.s = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=str(tmp),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="t",
        )
        self.s.instantiate(callbacks=self.cb)

    def init(self, **reals):
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        if reals:
            self.s.setReal([self.vr[k] for k in reals], list(reals.values()))
        self.s.exitInitializationMode()

    def close(self):
        try:
            self.s.terminate()
        finally:
            self.s.freeInstance()


def test_fmi_states_directly_and_step_rules(fractional_fmu, tmp_path):
    sl = _Slave(fractional_fmu, tmp_path)
    try:
        sl.init(h=0.001, u_c_z=25.0, u_c_x=1.0, soe_horizon=10.0)
        s = sl.s
        xs = [sl.vr[n] for n in ("x", "y", "z", "vx", "vy", "vz")]
        for k in range(50):
            s.doStep(k * 0.01, 0.01)
        state = s.getFMUstate()
        blob = s.serializeFMUstate(state)
        for k in range(50, 100):
            s.doStep(k * 0.01, 0.01)
        ref = s.getReal(xs)
        s.setFMUstate(state)
        for k in range(50, 100):
            s.doStep(k * 0.01, 0.01)
        assert s.getReal(xs) == ref
        s.freeFMUstate(state)
        restored = s.deSerializeFMUstate(blob)
        s.setFMUstate(restored)
        s.freeFMUstate(restored)
        for k in range(50, 100):
            s.doStep(k * 0.01, 0.01)
        assert s.getReal(xs) == ref
        # fmpy's float step sizes (e.g. 0.009999999999999981) are whole numbers of h within 1e-9
        s.doStep(1.0, 0.01 - 2e-17)
        # not a whole number of internal steps: fmi2Error and the reason in the log
        with pytest.raises(Exception):  # noqa: B017 - fmpy raises a bare Exception
            s.doStep(1.01, 0.0105)
        assert "not a whole number of internal steps" in sl.log[-1]
        # a communication point that is not the FMU's time (a skipped step without setFMUstate)
        with pytest.raises(Exception):  # noqa: B017 - fmpy raises a bare Exception
            s.doStep(1.05, 0.01)
        assert "is internal step 1050 but the FMU is at step 1010" in sl.log[-1]
        with pytest.raises(Exception):  # noqa: B017 - fmpy raises a bare Exception
            s.deSerializeFMUstate(b"garbage" * 20)
        assert "not a state of this FMU" in " ".join(sl.log[-2:])
    finally:
        sl.close()


def test_bad_parameters_are_refused_with_their_name(fractional_fmu, tmp_path):
    sl = _Slave(fractional_fmu, tmp_path)
    try:
        sl.s.setupExperiment(startTime=0.0)
        sl.s.enterInitializationMode()
        sl.s.setInteger([sl.vr["n_payload"]], [9])
        with pytest.raises(Exception):  # noqa: B017 - fmpy raises a bare Exception
            sl.s.exitInitializationMode()
        assert "n_payload" in sl.log[-1]
    finally:
        sl.close()


def test_fmuplant_reports_fmu_errors(fractional_fmu):
    sc = apply_overrides(load_scenario("example2"), duration=1.0)
    with FMUPlant(fractional_fmu, sc, [0]) as plant:
        with pytest.raises(FMUError, match="reset"):
            plant.step(np.zeros((1, 3)), 0)
        plant.reset()
        with pytest.raises(ConfigError, match="shape"):
            plant.step(np.zeros((2, 3)), 0)
        plant.step(np.array([[0.0, 0.0, 25.0]]), 0)
        plant._k = 5  # a master that skips steps: the FMU itself refuses, FMUError carries its log
        with pytest.raises(FMUError, match="is internal step 50 but the FMU is at step 10"):
            plant.step(np.array([[0.0, 0.0, 25.0]]), 5)
