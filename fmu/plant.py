"""FMUPlant: the plant contract of docs/ARCHITECTURE.md served by a plant FMU through fmpy.

One FMI 2.0 co-simulation instance per vehicle (``FMU2Slave``), each set up
from the scenario (``vehicle_params``: every vehicle field, the initial state,
the internal step ``h = dt / plant_substeps`` and the memory), stepped with
``doStep(k * dt, dt)`` holding that control step's commanded force. Any FMU
with the ports of ``fmu/variables.py`` (or a mapping of its names, see
``fmu/mapping.py``) can serve; missing or wrongly typed variables raise
:class:`~fomuav_link.errors.FMUVariableError` listing what the FMU offers.

Lifecycle: the constructor only checks and stores (no I/O); ``reset()``
builds the FMU on first use if ``path`` is None (into the cache of
``fmu.build.cached_fmu``), extracts it, instantiates and initialises every
vehicle; ``close()`` (or leaving the ``with`` block) terminates and frees
every instance and removes the extracted files, whatever happened.

``get_state()`` returns serialised FMU states (bytes, one per vehicle) and the
control step; ``set_state()`` de-serialises and restores them, bit-identically.
"""

from __future__ import annotations

import shutil
import tempfile
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fomuav_link.errors import ConfigError, FMUError, FMUVariableError, NumericalError
from fomuav_link.model.plant import PlantOutput, check_command
from fomuav_link.scenario import AxisSignal, Scenario

from .mapping import OPTIONAL_OUTPUTS, resolve_mapping
from .variables import AXES, MAX_PAYLOAD, MAX_TERMS, VARIABLES

__all__ = ["FMUPlant", "vehicle_params", "sidecar_mapping_path"]

_TYPE_OF = {v.name: v.type for v in VARIABLES}
_CAUSALITY_OF = {v.name: v.causality for v in VARIABLES}
INPUTS = ("u_c_x", "u_c_y", "u_c_z")
STATE_OUTPUTS = ("x", "y", "z", "vx", "vy", "vz")
_LOG_KEEP = 20


def _signal_params(prefix: str, signal: AxisSignal, where: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for ax, terms in zip(AXES, signal.axes()):
        if len(terms) > MAX_TERMS:
            raise ConfigError(
                f"{where}.{ax}: the FMU takes at most {MAX_TERMS} sinusoid terms per axis, got {len(terms)}"
            )
        out[f"n_{prefix}_{ax}"] = len(terms)
        for i, term in enumerate(terms, start=1):
            p = f"{prefix}_{ax}_{i}"
            out[f"{p}_amp"] = float(term.amp)
            out[f"{p}_omega"] = float(term.omega)
            out[f"{p}_phase"] = float(term.phase)
            out[f"{p}_cos"] = term.fn == "cos"
    return out


def vehicle_params(scenario: Scenario, vid: int) -> dict[str, Any]:
    """Every FMU parameter (our names) for follower ``vid`` of ``scenario``: model constants,
    vehicle fields, initial state and numerics. Values are float, int or bool."""
    fol = scenario.follower(vid)
    veh = scenario.vehicle_of(vid)
    where = f"followers[{scenario.follower_ids.index(vid)}].vehicle"
    num = scenario.numerics
    p: dict[str, Any] = {
        "alpha": float(scenario.model.alpha),
        "g": float(scenario.model.g),
        "m_u": float(veh.m_u),
        "h": float(scenario.clock.dt) / int(scenario.clock.plant_substeps),  # = FractionalPlant.h
        "memory_soe": num.memory == "soe",
        "soe_tol": float(num.soe_tol),
        "soe_horizon": float(num.horizon(scenario.clock)),  # = FractionalPlant.horizon
    }
    for j, ax in enumerate(AXES):
        p[f"effectiveness_{ax}"] = float(veh.effectiveness[j])
        p[f"sat_lower_{ax}"] = float(veh.saturation.lower[j])
        p[f"sat_upper_{ax}"] = float(veh.saturation.upper[j])
        p[f"x0_{ax}"] = float(fol.x0[j])
        p[f"v0_{ax}"] = float(fol.v0[j])
    if len(veh.payload) > MAX_PAYLOAD:
        raise ConfigError(f"{where}.payload: the FMU takes at most {MAX_PAYLOAD} breakpoints, got {len(veh.payload)}")
    p["n_payload"] = len(veh.payload)
    for i, bp in enumerate(veh.payload, start=1):
        p[f"payload_t_{i}"] = float(bp.t)
        p[f"payload_mass_{i}"] = float(bp.mass)
        p[f"payload_ramp_{i}"] = float(bp.ramp)
    p.update(_signal_params("bias", veh.bias, f"{where}.bias"))
    p.update(_signal_params("dist", veh.disturbance, f"{where}.disturbance"))
    return p


def sidecar_mapping_path(fmu_path: str | Path) -> Path:
    """``<dir>/<stem>.map.toml`` for ``<dir>/<stem>.fmu``: the mapping FMUPlant uses by default."""
    p = Path(fmu_path)
    return p.with_name(p.stem + ".map.toml")


@dataclass(frozen=True)
class _Port:
    ours: str
    theirs: str
    vr: int


class _Resolved:
    """Value references of one FMU for our names (after the mapping)."""

    def __init__(self, md, mapping: dict[str, str], param_names: Sequence[str]):
        by_name = {v.name: v for v in md.modelVariables}
        problems: list[str] = []

        def find(ours: str, causality: set[str], optional: bool) -> _Port | None:
            theirs = mapping.get(ours, ours)
            if theirs == "":
                return None
            var = by_name.get(theirs)
            if var is None:
                if optional and ours not in mapping:
                    return None
                problems.append(f"{ours!r} -> {theirs!r}: no such variable")
                return None
            want = _TYPE_OF[ours]
            if var.type != want:
                problems.append(f"{ours!r} -> {theirs!r}: has type {var.type}, expected {want}")
                return None
            if var.causality not in causality:
                problems.append(
                    f"{ours!r} -> {theirs!r}: has causality {var.causality}, expected {'/'.join(sorted(causality))}"
                )
                return None
            return _Port(ours, theirs, var.valueReference)

        self.inputs = [find(n, {"input"}, False) for n in INPUTS]
        self.states = [find(n, {"output"}, False) for n in STATE_OUTPUTS]
        self.optional = {n: find(n, {"output"}, True) for n in OPTIONAL_OUTPUTS}
        self.params = {n: find(n, {"parameter"}, False) for n in param_names}
        if problems:
            offered = ", ".join(f"{v.name} ({v.causality} {v.type})" for v in md.modelVariables)
            raise FMUVariableError(
                f"FMU {md.modelName!r} does not offer the plant's variables: {'; '.join(problems)}. "
                f"Map them (our name -> FMU name, '' for an absent parameter) or use another FMU. "
                f"The FMU offers: {offered}"
            )


class FMUPlant:
    """The plant of ``vehicle_ids`` (global follower ids) of ``scenario``, one FMU instance each.

    Args:
        path: the plant FMU (.fmu); None builds FractionalUAVPlant on first use (cached).
        scenario: the scenario (vehicles, clock, numerics).
        vehicle_ids: followers to host, in this order (default: all followers).
        mapping: our variable name -> FMU variable name (dict or mapping TOML file), see fmu/mapping.py.
            None: the identity, or the sidecar file ``<fmu stem>.map.toml`` next to the FMU if
            there is one (``fomuav fmu build --variant integer --out X.fmu`` writes ``X.map.toml``).

    Contract (docs/ARCHITECTURE.md "model"): ``reset() -> PlantOutput`` (k = 0),
    ``step(u_c (n, 3) N NEU, k) -> PlantOutput`` (k + 1), ``get_state()`` / ``set_state()``,
    ``close()``; a context manager.
    """

    def __init__(
        self,
        path: str | Path | None,
        scenario: Scenario,
        vehicle_ids: Sequence[int] | None = None,
        mapping: Mapping[str, object] | str | Path | None = None,
    ):
        ids = tuple(scenario.follower_ids if vehicle_ids is None else (int(i) for i in vehicle_ids))
        if not ids:
            raise ConfigError("vehicle_ids: need at least one follower id")
        if len(set(ids)) != len(ids):
            raise ConfigError(f"vehicle_ids: duplicates in {list(ids)}")
        self.scenario = scenario
        self.vehicle_ids = ids
        self.path = None if path is None else Path(path)
        self.mapping = resolve_mapping(mapping) if mapping is not None else None  # None: resolved at open
        self.dt = float(scenario.clock.dt)
        self.substeps = int(scenario.clock.plant_substeps)
        self._params = [vehicle_params(scenario, i) for i in ids]  # ConfigError for unknown ids
        self._slaves: list[Any] = []
        self._unzip: str | None = None
        self._resolved: _Resolved | None = None
        self._k = 0
        self._log: deque[str] = deque(maxlen=_LOG_KEEP)
        self._fallback = None  # Python model of the outputs the FMU lacks

    # ------------------------------------------------------------------ lifecycle

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return len(self.vehicle_ids)

    @property
    def k(self) -> int:
        """The control step the plant is at."""
        return self._k

    def __enter__(self) -> FMUPlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _open(self) -> None:
        import fmpy
        from fmpy.fmi2 import FMU2Slave

        if self.path is None:
            from .build import cached_fmu

            self.path = cached_fmu("fractional")
        if not self.path.is_file():
            raise FMUError(f"FMU not found: {self.path}")
        if self.mapping is None:
            sidecar = sidecar_mapping_path(self.path)
            self.mapping = resolve_mapping(sidecar) if sidecar.is_file() else {}
        try:
            md = fmpy.read_model_description(str(self.path))
        except Exception as exc:  # fmpy raises bare exceptions for bad zips/xml
            raise FMUError(f"cannot read the model description of {self.path}: {exc}") from None
        if md.fmiVersion != "2.0" or md.coSimulation is None:
            raise FMUError(
                f"{self.path}: need an FMI 2.0 co-simulation FMU, got FMI {md.fmiVersion} "
                f"{'with' if md.coSimulation else 'without'} co-simulation"
            )
        self._resolved = _Resolved(md, self.mapping, sorted(self._params[0]))
        self._unzip = tempfile.mkdtemp(prefix="fomuav-fmu-")
        try:
            fmpy.extract(str(self.path), self._unzip)
            self._callbacks = self._make_callbacks()
            for vid in self.vehicle_ids:
                slave = FMU2Slave(
                    guid=md.guid,
                    unzipDirectory=self._unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=f"uav{vid}",
                )
                try:
                    slave.instantiate(callbacks=self._callbacks, loggingOn=False)
                except Exception as exc:
                    slave.freeLibrary()
                    raise FMUError(
                        f"cannot instantiate {self.path} for vehicle {vid}: {exc}{self._last_log()}"
                    ) from None
                self._slaves.append(slave)
        except BaseException:
            self.close()
            raise
        self._md = md
        self._fallback = self._make_fallback()
        self._prepare_io()

    def _make_callbacks(self):
        from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        def logger(env, name, status, category, message):
            text = message.decode("utf-8", "replace") if message else ""
            who = name.decode("utf-8", "replace") if name else "?"
            self._log.append(f"[{who}] {text}")

        cb = fmi2CallbackFunctions()
        self._logger_ref = fmi2CallbackLoggerTYPE(logger)  # keep alive while instances exist
        cb.logger = self._logger_ref
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        return cb

    def _last_log(self) -> str:
        return (" -- FMU log: " + " | ".join(self._log)) if self._log else ""

    def _make_fallback(self):
        """Python twins of the optional outputs the FMU lacks (m_true, u_applied, saturated)."""
        assert self._resolved is not None
        if all(p is not None for p in self._resolved.optional.values()):
            return None
        from fomuav_link.model.plant import PlantParams

        return PlantParams.from_scenario(self.scenario, self.vehicle_ids)

    def _prepare_io(self) -> None:
        from fmpy.fmi2 import fmi2Boolean, fmi2Real, fmi2ValueReference

        r = self._resolved
        assert r is not None
        n_in = len(r.inputs)
        self._in_vr = (fmi2ValueReference * n_in)(*[p.vr for p in r.inputs])
        self._in_val = (fmi2Real * n_in)()
        real_out = list(r.states) + [r.optional[n] for n in ("m_true", "u_x", "u_y", "u_z") if r.optional[n]]
        self._real_names = [p.ours for p in real_out]
        self._out_vr = (fmi2ValueReference * len(real_out))(*[p.vr for p in real_out])
        self._out_val = (fmi2Real * len(real_out))()
        bool_out = [r.optional[n] for n in ("saturated_x", "saturated_y", "saturated_z") if r.optional[n]]
        self._bool_cols = [AXES.index(p.ours[-1]) for p in bool_out]
        self._m_col = self._real_names.index("m_true") if "m_true" in self._real_names else None
        self._u_cols = [self._real_names.index(f"u_{a}") for a in AXES if f"u_{a}" in self._real_names]
        self._bout_vr = (fmi2ValueReference * len(bool_out))(*[p.vr for p in bool_out])
        self._bout_val = (fmi2Boolean * len(bool_out))()

    def close(self) -> None:
        """Terminate and free every instance, remove the extracted FMU (idempotent)."""
        slaves, self._slaves = self._slaves, []
        errors = []
        for slave in slaves:
            try:
                try:
                    slave.terminate()
                finally:
                    slave.freeInstance()
            except Exception as exc:  # keep freeing the others
                errors.append(str(exc))
        if self._unzip is not None:
            shutil.rmtree(self._unzip, ignore_errors=True)
            self._unzip = None
        if errors:
            raise FMUError(f"closing the FMU instances: {'; '.join(errors)}{self._last_log()}")

    def __del__(self):  # a safety net only; use close() / with
        try:
            if self._slaves:
                self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ FMI calls

    def _call(self, what: str, vid: int, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:
            raise FMUError(f"{what} failed for vehicle {vid}: {exc}{self._last_log()}") from None

    def _initialise(self, slave, vid: int, params: dict[str, Any]) -> None:
        r = self._resolved
        assert r is not None
        self._call("fmi2SetupExperiment", vid, slave.setupExperiment, None, 0.0, float(self.scenario.clock.duration))
        self._call("fmi2EnterInitializationMode", vid, slave.enterInitializationMode)
        reals, ints, bools = [], [], []
        for name, value in params.items():
            port = r.params[name]
            if port is None:
                continue
            {"Real": reals, "Integer": ints, "Boolean": bools}[_TYPE_OF[name]].append((port.vr, value))
        if reals:
            self._call("fmi2SetReal (parameters)", vid, slave.setReal, [v for v, _ in reals], [x for _, x in reals])
        if ints:
            self._call("fmi2SetInteger (parameters)", vid, slave.setInteger, [v for v, _ in ints], [x for _, x in ints])
        if bools:
            self._call(
                "fmi2SetBoolean (parameters)", vid, slave.setBoolean, [v for v, _ in bools], [x for _, x in bools]
            )
        self._call("fmi2SetReal (inputs)", vid, slave.setReal, [p.vr for p in r.inputs], [0.0, 0.0, 0.0])
        self._call("fmi2ExitInitializationMode", vid, slave.exitInitializationMode)

    def reset(self) -> PlantOutput:
        """(Re)initialise every instance from the scenario; the output at ``k = 0``."""
        if not self._slaves:
            self._open()
        else:
            for slave, vid in zip(self._slaves, self.vehicle_ids):
                self._call("fmi2Reset", vid, slave.reset)
        for slave, vid, params in zip(self._slaves, self.vehicle_ids, self._params):
            self._initialise(slave, vid, params)
        self._k = 0
        return self._read(0, None)

    def _read(self, k: int, u_c: np.ndarray | None) -> PlantOutput:
        n = self.n
        vals = np.empty((n, len(self._real_names)))
        view = np.ctypeslib.as_array(self._out_val)
        bools = np.zeros((n, 3), dtype=bool)
        for i, (slave, vid) in enumerate(zip(self._slaves, self.vehicle_ids)):
            self._call(
                "fmi2GetReal", vid, slave.fmi2GetReal, slave.component, self._out_vr, len(self._out_vr), self._out_val
            )
            vals[i] = view
            if self._bool_cols:
                self._call(
                    "fmi2GetBoolean",
                    vid,
                    slave.fmi2GetBoolean,
                    slave.component,
                    self._bout_vr,
                    len(self._bout_vr),
                    self._bout_val,
                )
                for j, col in enumerate(self._bool_cols):
                    bools[i, col] = bool(self._bout_val[j])
        t = k * self.dt
        x, v = vals[:, 0:3].copy(), vals[:, 3:6].copy()  # states come first (_prepare_io)
        fb = self._fallback
        m_true = vals[:, self._m_col].copy() if self._m_col is not None else fb.payload.total_mass(t)
        if k == 0:  # the contract: no force applied yet
            return PlantOutput(
                k=0, t=t, x=x, v=v, m_true=m_true, u_applied=np.zeros((n, 3)), saturated=np.zeros((n, 3), dtype=bool)
            )
        if fb is None:
            u = vals[:, self._u_cols].copy()
            return PlantOutput(k=k, t=t, x=x, v=v, m_true=m_true, u_applied=u, saturated=bools)
        act = fb.actuator.apply(u_c, t)  # the Python twin of what the FMU does not report
        u = act.u.copy()
        sat = act.saturated.copy()
        for j, a in enumerate(AXES):
            if f"u_{a}" in self._real_names:
                u[:, j] = vals[:, self._real_names.index(f"u_{a}")]
            if j in self._bool_cols:
                sat[:, j] = bools[:, j]
        return PlantOutput(k=k, t=t, x=x, v=v, m_true=m_true, u_applied=u, saturated=sat)

    def step(self, u_c: np.ndarray, k: int) -> PlantOutput:
        """Advance every vehicle from control step ``k`` to ``k + 1`` holding ``u_c`` (n, 3) N NEU."""
        if not self._slaves:
            raise FMUError("FMUPlant.step: call reset() first (the FMU instances are not initialised)")
        u = check_command(u_c, k, self._k, self.vehicle_ids)
        t_c = k * self.dt
        for i, (slave, vid) in enumerate(zip(self._slaves, self.vehicle_ids)):
            self._in_val[0], self._in_val[1], self._in_val[2] = u[i, 0], u[i, 1], u[i, 2]
            self._call("fmi2SetReal (u_c)", vid, slave.fmi2SetReal, slave.component, self._in_vr, 3, self._in_val)
            self._call(
                f"fmi2DoStep(t={t_c!r}, dt={self.dt!r})", vid, slave.fmi2DoStep, slave.component, t_c, self.dt, 1
            )
        out = self._read(k + 1, u)
        if not (np.all(np.isfinite(out.x)) and np.all(np.isfinite(out.v))):
            raise NumericalError(f"FMU plant state non-finite at step {k + 1}")
        self._k = k + 1
        return out

    # ------------------------------------------------------------------ states

    def get_state(self) -> dict:
        """``{"k": int, "fmu": [bytes, ...]}``: the serialised FMU state of every vehicle."""
        if not self._slaves:
            raise FMUError("FMUPlant.get_state: call reset() first")
        blobs = []
        for slave, vid in zip(self._slaves, self.vehicle_ids):
            st = self._call("fmi2GetFMUstate", vid, slave.getFMUstate)
            try:
                blobs.append(self._call("fmi2SerializeFMUstate", vid, slave.serializeFMUstate, st))
            finally:
                slave.freeFMUstate(st)
        return {"k": self._k, "fmu": blobs}

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` snapshot (of a plant with the same FMU and vehicles)."""
        if not self._slaves:
            self._open()
        try:
            k, blobs = int(state["k"]), list(state["fmu"])
        except (KeyError, TypeError, ValueError):
            raise ConfigError("state: must be a dict from FMUPlant.get_state() (keys k, fmu)") from None
        if len(blobs) != self.n or not all(isinstance(b, (bytes, bytearray)) for b in blobs):
            raise ConfigError(f"state['fmu']: need {self.n} serialised states (bytes), got {len(blobs)}")
        for slave, vid, blob in zip(self._slaves, self.vehicle_ids, blobs):
            st = self._call("fmi2DeSerializeFMUstate", vid, slave.deSerializeFMUstate, bytes(blob))
            try:
                self._call("fmi2SetFMUstate", vid, slave.setFMUstate, st)
            finally:
                slave.freeFMUstate(st)
        self._k = k

    @property
    def fmu_log(self) -> tuple[str, ...]:
        """The last messages the FMU logged (errors always, others when logging is on)."""
        return tuple(self._log)
