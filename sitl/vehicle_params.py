"""The parameter list of one vehicle: PX4 names where PX4 has the parameter, ``FOM_*`` for the
plant (live: payload, effectiveness, bias / disturbance amplitude factors, saturation) and the
autopilot's gains. The table is in docs/autopilot.md; :mod:`.params` has the protocol.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from .params import INT32, REAL32, Param, ParamTable

__all__ = ["PlantAccess", "vehicle_parameters", "PLANT_PARAMS"]

_AXES = "XYZ"
#: FOM_* name -> (plant parameter, axis or None)
PLANT_PARAMS: dict[str, tuple[str, int | None]] = {"FOM_PAYLOAD": ("payload", None)}
for _j, _a in enumerate(_AXES):
    PLANT_PARAMS[f"FOM_G_{_a}"] = ("effectiveness", _j)
    PLANT_PARAMS[f"FOM_BIAS_K_{_a}"] = ("bias_scale", _j)
    PLANT_PARAMS[f"FOM_DIST_K_{_a}"] = ("disturbance_scale", _j)
    PLANT_PARAMS[f"FOM_SAT_LO_{_a}"] = ("lower", _j)
    PLANT_PARAMS[f"FOM_SAT_HI_{_a}"] = ("upper", _j)
_BOUNDS = {
    "payload": (0.0, 20.0),
    "effectiveness": (0.01, 1.0),
    "bias_scale": (0.0, 100.0),
    "disturbance_scale": (0.0, 100.0),
    "lower": (-1e4, 1e4),
    "upper": (-1e4, 1e4),
}


@dataclass(frozen=True)
class PlantAccess:
    """Read and write the live parameters of one vehicle's plant: ``get(name, axis) -> float``,
    ``set(name, axis, value)`` (raises ConfigError to refuse: out of the plant's bounds); names as :data:`fomuav_link.model.plant.LIVE_PARAMETERS`."""

    get: Callable[[str, int | None], float]
    set: Callable[[str, int | None, float], None]


def vehicle_parameters(vehicle, plant: PlantAccess | None) -> ParamTable:
    """The :class:`ParamTable` of ``vehicle`` (a :class:`~.vehicle.VehicleEndpoint`)."""
    fl = vehicle.flight
    p = vehicle.p
    params: list[Param] = [
        Param("MAV_SYS_ID", INT32, p.system_id, 1, 255, read_only=True, doc="system id (vehicle id + 1)"),
        Param("MAV_COMP_ID", INT32, 1, 1, 1, read_only=True),
        Param("MAV_TYPE", INT32, 2, read_only=True, doc="quadrotor"),
        Param("MAV_PROTO_VER", INT32, 2, read_only=True),
        Param("SYS_AUTOSTART", INT32, 10016, read_only=True),
        Param("SYS_AUTOCONFIG", INT32, 0, 0, 2),
        Param("SYS_PARAM_VER", INT32, 1, read_only=True),
        Param("SYS_HITL", INT32, 0, read_only=True),
    ]

    def setting(name: str, field: str, lo: float, hi: float, doc: str) -> Param:
        return Param(
            name,
            REAL32,
            0.0,
            lo,
            hi,
            getter=lambda: getattr(fl.spec, field),
            setter=lambda v: fl.set_setting(field, v),
            doc=doc,
        )

    params += [
        setting("MIS_TAKEOFF_ALT", "takeoff_alt", 0.1, 1000.0, "take-off altitude above the take-off point, m"),
        setting("RTL_RETURN_ALT", "rtl_alt", 0.0, 1000.0, "RTL altitude above home, m"),
        setting("NAV_ACC_RAD", "acceptance_radius", 0.05, 100.0, "waypoint / take-off acceptance radius, m"),
        setting("COM_DISARM_LAND", "disarm_land", 0.0, 20.0, "auto-disarm after landing, s"),
        setting("COM_DISARM_PRFLT", "disarm_preflight", 0.0, 60.0, "auto-disarm armed on the ground, s"),
        setting("MPC_XY_VEL_MAX", "xy_speed", 0.1, 20.0, "horizontal speed of the reference, m/s"),
        setting("MPC_Z_VEL_MAX_UP", "up_speed", 0.1, 8.0, "climb speed of the reference, m/s"),
        setting("MPC_Z_VEL_MAX_DN", "down_speed", 0.1, 4.0, "descent speed of the reference, m/s"),
        setting("MPC_LAND_SPEED", "land_speed", 0.1, 4.0, "landing descent speed, m/s"),
        setting("LNDMC_TRIG_TIME", "landed_time", 0.0, 10.0, "ground contact before 'landed', s"),
        Param(
            "COM_OF_LOSS_T",
            REAL32,
            0.0,
            0.01,
            60.0,
            getter=lambda: fl.cfg.offboard_timeout,
            setter=lambda v: setattr(fl, "cfg", replace(fl.cfg, offboard_timeout=v)),
            doc="offboard setpoint timeout, s (scenario vehicle.setpoint_timeout)",
        ),
    ]

    def gain(name: str, field: str, lo: float, hi: float) -> Param:
        def put(v: float) -> None:
            fl.ap.set_gains(**{field: v})

        return Param(name, REAL32, 0.0, lo, hi, getter=lambda: getattr(fl.ap.spec, field), setter=put)

    params += [
        gain("FOM_AP_L1", "lambda1", 1e-3, 100.0),
        gain("FOM_AP_L2", "lambda2", 1e-3, 100.0),
        gain("FOM_AP_RHO", "rho", 0.01, 0.99),
        gain("FOM_AP_K1", "k1", 1e-3, 100.0),
        gain("FOM_AP_K2", "k2", 1e-3, 100.0),
        gain("FOM_AP_GAM_M", "gamma_m", 1e-3, 100.0),
        gain("FOM_AP_MHAT0", "m_hat0", 0.01, 100.0),
        gain("FOM_AP_PHI", "phi", 1e-4, 10.0),
        Param("FOM_AIRFRAME_M", REAL32, float(p.m_u), read_only=True, doc="airframe mass the autopilot knows, kg"),
        Param("FOM_MAX_THRUST", REAL32, float(p.max_thrust), read_only=True, doc="thrust at normalised 1, N"),
    ]
    if plant is not None:
        for name, (pname, axis) in PLANT_PARAMS.items():
            lo, hi = _BOUNDS[pname]
            params.append(
                Param(
                    name,
                    REAL32,
                    0.0,
                    lo,
                    hi,
                    getter=(lambda pn=pname, ax=axis: plant.get(pn, ax)),
                    setter=(lambda v, pn=pname, ax=axis: plant.set(pn, ax, v)),
                    doc=f"plant {pname}" + ("" if axis is None else f" axis {axis}"),
                )
            )
    # parameters QGroundControl expects to exist (PX4 force-registers them; PX4-NOTES 6)
    for name, kind, value in (
        ("BAT_CRIT_THR", REAL32, 0.07),
        ("BAT_EMERGEN_THR", REAL32, 0.05),
        ("BAT_LOW_THR", REAL32, 0.15),
        ("CAL_ACC0_ID", INT32, 1),
        ("CAL_GYRO0_ID", INT32, 1),
        ("CAL_MAG0_ID", INT32, 1),
        ("CAL_MAG0_ROT", INT32, 0),
        ("SENS_BOARD_ROT", INT32, 0),
        ("SENS_BOARD_X_OFF", REAL32, 0.0),
        ("SENS_BOARD_Y_OFF", REAL32, 0.0),
        ("SENS_BOARD_Z_OFF", REAL32, 0.0),
        ("SENS_DPRES_OFF", REAL32, 0.0),
        ("TRIG_MODE", INT32, 0),
        ("UAVCAN_ENABLE", INT32, 0),
    ):
        params.append(Param(name, kind, value))
    return ParamTable(params)
