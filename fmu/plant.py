"""FMUPlant: the plant contract of docs/ARCHITECTURE.md served by a plant FMU through fmpy.

One FMI 2.0 or 3.0 co-simulation instance per vehicle (``FMU2Slave`` / ``FMU3Slave``), each set up
from the scenario (``vehicle_params``: every vehicle field, the initial state,
the internal step ``h = dt / plant_substeps`` and the memory), stepped with
``doStep(k * dt, dt)`` holding that control step's commanded force. Any FMU
with the minimal contract of ``fmu/contract.py`` (inputs ``u_c_x..z``, outputs
``x, y, z``, under its own names through ``fmu/mapping.py``) can serve; what
else it lacks is named in :attr:`FMUPlant.contract`; a missing or wrongly
typed required port raises :class:`~fomuav_link.errors.FMUVariableError`
listing what the FMU offers (exit 2).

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
from pathlib import Path
from typing import Any

import numpy as np

from fomuav_link.errors import BadFMUError, ConfigError, FMUError, NumericalError
from fomuav_link.fractional import CaputoDerivative
from fomuav_link.model.plant import PlantOutput, check_command
from fomuav_link.scenario import AxisSignal, Scenario

from .contract import PlantContract, read_plant_fmu, resolve_contract
from .mapping import Target, resolve_mapping
from .variables import AXES, MAX_PAYLOAD, MAX_TERMS

__all__ = ["FMUPlant", "vehicle_params", "sidecar_mapping_path", "default_mapping"]

VELOCITY_OUTPUTS = ("vx", "vy", "vz")
_ERROR, _FATAL = 3, 4  # FMI status codes (2.0 and 3.0)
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


def default_mapping(fmu_path: str | Path, scenario: Scenario) -> dict[str, Target]:
    """The mapping used when none is given: the scenario's ``[plant.fmu.map]``, else the sidecar
    ``<stem>.map.toml`` beside the FMU, else none (names as they are)."""
    table = scenario.plant.fmu.map
    if table:
        try:
            return resolve_mapping(table)
        except ConfigError as exc:
            raise ConfigError(f"scenario [plant.fmu.map]: {exc}") from None
    sidecar = sidecar_mapping_path(fmu_path)
    return resolve_mapping(sidecar) if sidecar.is_file() else {}


class FMUPlant:
    """The plant of ``vehicle_ids`` (global follower ids) of ``scenario``, one FMU instance each.

    Args:
        path: the plant FMU (.fmu); None builds FractionalUAVPlant on first use (cached).
        scenario: the scenario (vehicles, clock, numerics).
        vehicle_ids: followers to host, in this order (default: all followers).
        mapping: our variable name -> FMU variable (dict or mapping TOML file), see fmu/mapping.py.
            None: the scenario's ``[plant.fmu.map]`` if it has one, else the sidecar file
            ``<fmu stem>.map.toml`` next to the FMU if there is one, else names as they are.
        strict: refuse (BadFMUError, exit 2) an FMU that lacks any feature of the contract.

    The FMU needs only the minimal contract (fmu/contract.py): what it lacks is in
    :attr:`contract` (``rows``), signals it does not give are NaN in the output and named in
    :attr:`absent` (``m_true``, ``u_applied``, ``saturated``), never computed in its place.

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
        strict: bool = False,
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
        self.strict = bool(strict)
        self.dt = float(scenario.clock.dt)
        self.substeps = int(scenario.clock.plant_substeps)
        self._params = [vehicle_params(scenario, i) for i in ids]  # ConfigError for unknown ids
        self._slaves: list[Any] = []
        self._unzip: str | None = None
        self._contract: PlantContract | None = None
        self._md = None
        self._k = 0
        self._log: deque[str] = deque(maxlen=_LOG_KEEP)
        self._deriv: CaputoDerivative | None = None  # D^a x when the FMU has no velocity outputs
        self._worst = 0  # the worst FMI status an instance returned (3 error, 4 fatal)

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

    @property
    def contract(self) -> PlantContract:
        """What the FMU offers and lacks for this scenario (reads the FMU on first use, builds
        the project's FMU if ``path`` is None; no instance is created). BadFMUError (exit 2) for
        an FMU that cannot serve."""
        if self._contract is None:
            if self.path is None:
                from .build import cached_fmu

                self.path = cached_fmu("fractional")
            md = read_plant_fmu(self.path)
            if self.mapping is None:
                self.mapping = default_mapping(self.path, self.scenario)
            names = sorted(set().union(*self._params))
            self._contract = resolve_contract(md, self.mapping, names, f"{md.modelName} ({self.path.name})")
            self._md = md
        return self._contract

    @property
    def absent(self) -> tuple[str, ...]:
        """RunResult series this FMU does not give (recorded as NaN / False): among ``m_true``,
        ``u_applied``, ``saturated``."""
        return self.contract.absent

    def _open(self) -> None:
        import fmpy

        contract = self.contract
        if self.strict:
            contract.check_strict()
        md = self._md
        self._fmi3 = str(md.fmiVersion).startswith("3")
        if self._fmi3:
            from fmpy.fmi3 import FMU3Slave as Slave
        else:
            from fmpy.fmi2 import FMU2Slave as Slave
        self._unzip = tempfile.mkdtemp(prefix="fomuav-fmu-")
        try:
            fmpy.extract(str(self.path), self._unzip)
            self._callbacks = None if self._fmi3 else self._make_callbacks()
            for vid in self.vehicle_ids:
                try:
                    slave = Slave(
                        guid=md.guid,
                        unzipDirectory=self._unzip,
                        modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=f"uav{vid}",
                    )
                except Exception as exc:
                    raise BadFMUError(f"cannot load the binary of {self.path}: {exc}") from None
                try:
                    if self._fmi3:
                        slave.instantiate(loggingOn=True, logMessage=self._make_logger3())
                    else:
                        slave.instantiate(callbacks=self._callbacks, loggingOn=True)  # errors reach _log
                except Exception as exc:
                    slave.freeLibrary()
                    raise FMUError(
                        f"cannot instantiate {self.path} for vehicle {vid}: {exc}{self._last_log()}"
                    ) from None
                self._slaves.append(slave)
        except BaseException:
            self.close()
            raise
        self._prepare_io()

    def _log_message(self, who: bytes | None, text: bytes | None) -> None:
        name = who.decode("utf-8", "replace") if who else "?"
        self._log.append(f"[{name}] {text.decode('utf-8', 'replace') if text else ''}")

    def _make_callbacks(self):
        from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        def logger(env, name, status, category, message):
            self._log_message(name, message)

        cb = fmi2CallbackFunctions()
        self._logger_ref = fmi2CallbackLoggerTYPE(logger)  # keep alive while instances exist
        cb.logger = self._logger_ref
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        return cb

    def _make_logger3(self):
        def logger(env, status, category, message):  # fmpy wraps it in fmi3LogMessageCallback
            self._log_message(b"fmi3", message)

        return logger

    def _last_log(self) -> str:
        return (" -- FMU log: " + " | ".join(m.replace("\n", " ") for m in self._log)) if self._log else ""

    def _prepare_io(self) -> None:
        c = self.contract
        self._in_vr = [p.vr for p in c.inputs]
        self._in_scale = np.array([p.scale for p in c.inputs])
        real_out = list(c.positions) + [
            c.outputs[n] for n in (*VELOCITY_OUTPUTS, "m_true", "u_x", "u_y", "u_z") if n in c.outputs
        ]
        self._real_names = [p.ours for p in real_out]
        self._out_vr = [p.vr for p in real_out]
        self._out_scale = np.array([p.scale for p in real_out])
        bool_out = [c.outputs[n] for n in ("saturated_x", "saturated_y", "saturated_z") if n in c.outputs]
        self._bool_cols = [AXES.index(p.ours[-1]) for p in bool_out]
        self._bout_vr = [p.vr for p in bool_out]
        self._v_cols = [self._real_names.index(n) for n in VELOCITY_OUTPUTS] if not c.derived_velocity else None
        self._m_col = self._real_names.index("m_true") if "m_true" in c.outputs else None
        self._u_cols = [self._real_names.index(f"u_{a}") for a in AXES] if "u_x" in c.outputs else None
        if self._fmi3:
            self._set_real = lambda s, vr, vals: s.setFloat64(vr, vals)
            self._get_real = lambda s, vr: s.getFloat64(vr)
            self._get_bool = lambda s, vr: s.getBoolean(vr)
            self._setters = {
                "Real": "setFloat64",
                "Float64": "setFloat64",
                "Integer": "setInt32",
                "Int32": "setInt32",
                "Boolean": "setBoolean",
            }
        else:
            from fmpy.fmi2 import fmi2Boolean, fmi2Real, fmi2ValueReference

            n_in, n_out, n_b = len(self._in_vr), len(self._out_vr), len(self._bout_vr)
            in_vr, in_val = (fmi2ValueReference * n_in)(*self._in_vr), (fmi2Real * n_in)()
            out_vr, out_val = (fmi2ValueReference * n_out)(*self._out_vr), (fmi2Real * n_out)()
            b_vr, b_val = (fmi2ValueReference * n_b)(*self._bout_vr), (fmi2Boolean * n_b)()
            out_view = np.ctypeslib.as_array(out_val)

            def set_real(s, vr, vals):
                in_val[0], in_val[1], in_val[2] = vals
                s.fmi2SetReal(s.component, in_vr, n_in, in_val)

            def get_real(s, vr):
                s.fmi2GetReal(s.component, out_vr, n_out, out_val)
                return out_view

            def get_bool(s, vr):
                s.fmi2GetBoolean(s.component, b_vr, n_b, b_val)
                return list(b_val)

            self._set_real, self._get_real, self._get_bool = set_real, get_real, get_bool
            self._setters = {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean"}
        if c.derived_velocity:
            num = self.scenario.numerics
            alpha = float(self.scenario.model.alpha)
            self._deriv = CaputoDerivative(  # the leaders' operator; a = 1: the backward difference
                alpha,
                self.dt,
                (self.n, 3),
                memory=num.memory,
                tol=num.soe_tol,
                horizon=num.horizon(self.scenario.clock),
            )

    def close(self) -> None:
        """Terminate and free every instance, remove the extracted FMU (idempotent). After an
        FMI error only fmi2FreeInstance is allowed; after a fatal status no call at all (FMI 2.0
        and 3.0: "irreparably corrupted", a call can crash the process): the instances are left."""
        slaves, self._slaves = self._slaves, []
        errors = []
        for slave in slaves if self._worst < _FATAL else ():
            try:
                try:
                    if self._worst < _ERROR:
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
            status = getattr(exc, "status", None)  # fmpy's FMICallException: the FMI status
            if isinstance(status, int):
                self._worst = max(self._worst, status)
            raise FMUError(f"{what} failed for vehicle {vid}: {exc}{self._last_log()}") from None

    def _initialise(self, slave, vid: int, params: dict[str, Any]) -> None:
        c = self.contract
        stop = float(self.scenario.clock.duration)
        if self._fmi3:
            self._call("fmi3EnterInitializationMode", vid, slave.enterInitializationMode, None, 0.0, stop)
        else:
            self._call("fmi2SetupExperiment", vid, slave.setupExperiment, None, 0.0, stop)
            self._call("fmi2EnterInitializationMode", vid, slave.enterInitializationMode)
        by_type: dict[str, list[tuple[int, Any]]] = {}
        for name, value in params.items():
            port = c.params.get(name)
            if port is None:
                continue
            if port.scale != 1.0:
                value = value / port.scale
            by_type.setdefault(port.type, []).append((port.vr, value))
        for fmi_type, pairs in by_type.items():
            setter = getattr(slave, self._setters[fmi_type])
            self._call(
                f"{self._setters[fmi_type]} (parameters)", vid, setter, [v for v, _ in pairs], [x for _, x in pairs]
            )
        self._call("set inputs", vid, getattr(slave, self._setters["Real"]), self._in_vr, [0.0, 0.0, 0.0])
        self._call("exitInitializationMode", vid, slave.exitInitializationMode)

    def reset(self) -> PlantOutput:
        """(Re)initialise every instance from the scenario; the output at ``k = 0``."""
        if not self._slaves:
            self._open()
        else:
            if self._worst >= _FATAL:
                raise FMUError(
                    f"{self.path}: an instance returned fmiFatal; the FMU cannot be reset (make a new plant)"
                )
            for slave, vid in zip(self._slaves, self.vehicle_ids):
                self._call("reset", vid, slave.reset)
            self._worst = 0  # fmiReset leaves an instance in error usable again
        for slave, vid, params in zip(self._slaves, self.vehicle_ids, self._params):
            self._initialise(slave, vid, params)
        if self._deriv is not None:
            self._deriv.reset()
        self._k = 0
        return self._read(0)

    def _read(self, k: int) -> PlantOutput:
        n = self.n
        vals = np.empty((n, len(self._real_names)))
        bools = np.zeros((n, 3), dtype=bool)
        for i, (slave, vid) in enumerate(zip(self._slaves, self.vehicle_ids)):
            vals[i] = self._call("getReal", vid, self._get_real, slave, self._out_vr)
            if self._bool_cols:
                got = self._call("getBoolean", vid, self._get_bool, slave, self._bout_vr)
                for j, col in enumerate(self._bool_cols):
                    bools[i, col] = bool(got[j])
        vals *= self._out_scale  # ours = scale * theirs (exact for 1 and -1)
        t = k * self.dt
        if not np.all(np.isfinite(vals[:, : 3 if self._v_cols is None else 6])):
            bad = [self.vehicle_ids[i] for i in np.flatnonzero(~np.all(np.isfinite(vals), axis=1))]
            names = [self._real_names[j] for j in np.flatnonzero(~np.all(np.isfinite(vals), axis=0))]
            raise NumericalError(
                f"the FMU returned a non-finite state at step {k} (t = {t:.6g} s) for vehicles {bad} "
                f"(outputs {', '.join(names)}){self._last_log()}"
            )
        x = vals[:, 0:3].copy()  # positions come first (_prepare_io)
        if self._v_cols is not None:
            v = vals[:, self._v_cols].copy()
        else:
            v = np.array(self._deriv.push(x), dtype=np.float64)
        m_true = vals[:, self._m_col].copy() if self._m_col is not None else np.full(n, np.nan)
        if k == 0:  # the contract: no force applied yet
            u0 = np.zeros((n, 3)) if self._u_cols is not None else np.full((n, 3), np.nan)
            return PlantOutput(k=0, t=t, x=x, v=v, m_true=m_true, u_applied=u0, saturated=np.zeros((n, 3), bool))
        u = vals[:, self._u_cols].copy() if self._u_cols is not None else np.full((n, 3), np.nan)
        return PlantOutput(k=k, t=t, x=x, v=v, m_true=m_true, u_applied=u, saturated=bools)

    def step(self, u_c: np.ndarray, k: int) -> PlantOutput:
        """Advance every vehicle from control step ``k`` to ``k + 1`` holding ``u_c`` (n, 3) N NEU."""
        if not self._slaves:
            raise FMUError("FMUPlant.step: call reset() first (the FMU instances are not initialised)")
        u = check_command(u_c, k, self._k, self.vehicle_ids) / self._in_scale  # theirs = ours / scale
        t_c = k * self.dt
        for i, (slave, vid) in enumerate(zip(self._slaves, self.vehicle_ids)):
            self._call(f"setting u_c at step {k}", vid, self._set_real, slave, self._in_vr, u[i].tolist())
            self._call(f"doStep at step {k} (t = {t_c!r} s, dt = {self.dt!r} s)", vid, self._do_step, slave, t_c)
        out = self._read(k + 1)
        self._k = k + 1
        return out

    def _do_step(self, slave, t_c: float) -> None:
        if self._fmi3:
            _event, terminate, early, _last = slave.doStep(t_c, self.dt)
            if terminate or early:
                raise FMUError(f"the FMU asked to {'terminate' if terminate else 'return early'}")
        else:
            slave.fmi2DoStep(slave.component, t_c, self.dt, 1)

    # ------------------------------------------------------------------ states

    def get_state(self) -> dict:
        """``{"k": int, "fmu": [bytes, ...], "deriv": ...}``: the serialised FMU state of every
        vehicle (and the derivative's memory when the velocity is derived)."""
        if not self._slaves:
            raise FMUError("FMUPlant.get_state: call reset() first")
        blobs = []
        for slave, vid in zip(self._slaves, self.vehicle_ids):
            st = self._call("getFMUState", vid, slave.getFMUState if self._fmi3 else slave.getFMUstate)
            try:
                ser = slave.serializeFMUState if self._fmi3 else slave.serializeFMUstate
                blobs.append(self._call("serializeFMUstate", vid, ser, st))
            finally:
                (slave.freeFMUState if self._fmi3 else slave.freeFMUstate)(st)
        deriv = self._deriv.get_state() if self._deriv is not None else None
        return {"k": self._k, "fmu": blobs, "deriv": deriv}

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
            de = slave.deserializeFMUState if self._fmi3 else slave.deSerializeFMUstate
            st = self._call("deSerializeFMUstate", vid, de, bytes(blob))
            try:
                self._call("setFMUstate", vid, slave.setFMUState if self._fmi3 else slave.setFMUstate, st)
            finally:
                (slave.freeFMUState if self._fmi3 else slave.freeFMUstate)(st)
        if self._deriv is not None and state.get("deriv") is not None:
            self._deriv.set_state(state["deriv"])
        self._k = k

    @property
    def fmu_log(self) -> tuple[str, ...]:
        """The last messages the FMU logged (errors always, others when logging is on)."""
        return tuple(self._log)
