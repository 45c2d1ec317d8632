"""The result of a run: named time series, why it ended, and npz/csv files.

A run of ``K`` control steps has ``K + 1`` states (k = 0..K) and ``K``
controls (k = 0..K-1, each held over ``[t_k, t_k+1)``). Shapes, with ``nf``
followers and ``nl`` leaders (ids in the scenario's order):

    t              (K+1,)          s, ``t[k] = k dt``
    x, v           (K+1, nf, 3)    followers' position m, a-order velocity m/s^a (NEU)
    e, ev          (K+1, nf, 3)    containment errors (the controller's leader sign), m, m/s^a
    hull_distance  (K+1, nf)       distance to the leaders' convex hull at t_k, m
    target         (K+1, nf, 3)    static containment target -L1^-1 L2 x_L(t_k), m
    m_true         (K+1, nf)       true total mass, kg
    x_leaders, v_leaders (K+1, nl, 3)
    s              (K, nf, 3)      sliding variable
    m_hat          (K, nf)         mass estimate used at step k, kg
    nn             (K, nf, 3)      NN compensation W^T Phi, N
    u_c            (K, nf, 3)      commanded force, N
    u_applied      (K, nf, 3)      force the actuator applied (after G, bias, saturation), N
    saturated      (K, nf, 3)      bool, the actuator clipped that axis

A plant that does not give a signal (a swapped FMU without ``m_true``,
``u_x..z`` or ``saturated_*`` outputs, fmu/contract.py) leaves it absent:
NaN (False for ``saturated``), with its name in ``absent``; it is never
computed in the plant's place, and the metrics that need it are "not
measured".

A run that diverged stops early: ``K`` is then the number of steps done and
``status`` says why. The distributed run's launcher builds a RunResult from
process logs; metrics, reports and plots take only a RunResult.
"""

from __future__ import annotations

import enum
import json
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .scenario import Scenario, dump_scenario_toml, parse_scenario

__all__ = ["RunStatus", "RunResult", "SERIES_STATES", "SERIES_CONTROLS", "ABSENT_ALLOWED"]


class RunStatus(str, enum.Enum):  # noqa: UP042 - str() must stay "RunStatus.X" for old logs
    """Why a run ended."""

    COMPLETED = "completed"
    DIVERGED = "diverged"
    INTERRUPTED = "interrupted"
    PROCESS_LOST = "process_lost"
    TIMEOUT = "timeout"
    FAILED = "failed"  # a component reported an error (e.g. the plant FMU's doStep); message says which
    INTERFERED = "interfered"  # someone other than the controllers acted on a vehicle (launch/interference.py)
    IO_ERROR = "io_error"  # the run's output could not be written (full disk, read-only file system)
    DEGRADED = "degraded"  # realtime: more late steps or deadline misses than the scenario allows


# name -> trailing shape kind: "3" (.., 3), "" (per vehicle scalar); the leading axes are
# (K+1, nf) for states, (K, nf) for controls, (K+1, nl) for the leaders.
SERIES_STATES = ("x", "v", "e", "ev", "hull_distance", "target", "m_true")
SERIES_LEADERS = ("x_leaders", "v_leaders")
SERIES_CONTROLS = ("s", "m_hat", "nn", "u_c", "u_applied", "saturated")
_SCALAR = {"hull_distance", "m_true", "m_hat"}
#: series a plant may leave absent (RunResult.absent)
ABSENT_ALLOWED = ("m_true", "u_applied", "saturated")


@dataclass
class RunResult:
    """Named time series of one run (shapes in the module docstring)."""

    scenario: Scenario
    status: RunStatus
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    e: np.ndarray
    ev: np.ndarray
    hull_distance: np.ndarray
    target: np.ndarray
    m_true: np.ndarray
    x_leaders: np.ndarray
    v_leaders: np.ndarray
    s: np.ndarray
    m_hat: np.ndarray
    nn: np.ndarray
    u_c: np.ndarray
    u_applied: np.ndarray
    saturated: np.ndarray
    message: str = ""
    info: dict = field(default_factory=dict)
    absent: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.status = RunStatus(self.status)
        self.absent = tuple(self.absent)
        bad = [a for a in self.absent if a not in ABSENT_ALLOWED]
        if bad:
            raise ConfigError(f"absent: {bad} cannot be absent (only {', '.join(ABSENT_ALLOWED)})")
        k1 = len(self.t)
        nf, nl = len(self.scenario.followers), len(self.scenario.leaders)
        if k1 < 1:
            raise ConfigError("t: a run has at least the state at k = 0")
        for name in SERIES_STATES + SERIES_LEADERS + SERIES_CONTROLS:
            arr = np.asarray(getattr(self, name))
            lead = (k1 - 1,) if name in SERIES_CONTROLS else (k1,)
            lead += (nl,) if name in SERIES_LEADERS else (nf,)
            want = lead if name in _SCALAR else lead + (3,)
            if arr.shape != want:
                raise ConfigError(f"{name}: expected shape {want}, got {arr.shape}")
            setattr(self, name, arr)

    @property
    def steps(self) -> int:
        """Number of control steps K in the result."""
        return len(self.t) - 1

    @property
    def dt(self) -> float:
        """Control step, s."""
        return self.scenario.clock.dt

    @property
    def e_norm(self) -> np.ndarray:
        """||e_i(t_k)|| over the axes, (K+1, nf) m."""
        return np.sqrt(np.sum(self.e * self.e, axis=-1))

    # ------------------------------------------------------------------ files

    def save(self, directory: str | Path, *, csv: bool = True) -> list[Path]:
        """Write ``timeseries.npz`` (everything, float64) and ``timeseries.csv`` (long format: one
        row per step and vehicle). Returns the paths written."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if isinstance(getattr(self, f.name), np.ndarray)}
        npz = d / "timeseries.npz"
        np.savez_compressed(
            npz,
            **arrays,
            status=np.array(self.status.value),
            message=np.array(self.message),
            scenario_toml=np.array(dump_scenario_toml(self.scenario)),
            info_json=np.array(json.dumps(self.info, default=str)),
            absent_json=np.array(json.dumps(list(self.absent))),
        )
        out = [npz]
        if csv:
            out.append(self._write_csv(d / "timeseries.csv"))
        return out

    def _write_csv(self, path: Path) -> Path:
        k1, nf = self.x.shape[:2]
        nl = self.x_leaders.shape[1]
        cols = [
            "k",
            "t",
            "vehicle",
            "leader",
            "x",
            "y",
            "z",
            "vx",
            "vy",
            "vz",
            "ex",
            "ey",
            "ez",
            "e_norm",
            "hull_distance",
            "m_true",
            "m_hat",
            "sx",
            "sy",
            "sz",
            "ucx",
            "ucy",
            "ucz",
            "ux",
            "uy",
            "uz",
        ]
        nan3 = np.full((1, nf, 3), np.nan)
        nan1 = np.full((1, nf), np.nan)
        ctrl = lambda a, pad: np.concatenate((a, pad), axis=0)  # noqa: E731 - controls have K rows
        ks = np.arange(k1, dtype=np.float64)
        fol = np.concatenate(
            [
                np.broadcast_to(ks[:, None, None], (k1, nf, 1)),
                np.broadcast_to(self.t[:, None, None], (k1, nf, 1)),
                np.broadcast_to(np.array(self.scenario.follower_ids, float)[None, :, None], (k1, nf, 1)),
                np.zeros((k1, nf, 1)),
                self.x,
                self.v,
                self.e,
                self.e_norm[..., None],
                self.hull_distance[..., None],
                self.m_true[..., None],
                ctrl(self.m_hat, nan1)[..., None],
                ctrl(self.s, nan3),
                ctrl(self.u_c, nan3),
                ctrl(self.u_applied, nan3),
            ],
            axis=-1,
        )
        lead = np.full((k1, nl, len(cols)), np.nan)
        lead[..., 0] = ks[:, None]
        lead[..., 1] = self.t[:, None]
        lead[..., 2] = np.array(self.scenario.leader_ids, float)[None, :]
        lead[..., 3] = 1.0
        lead[..., 4:7] = self.x_leaders
        lead[..., 7:10] = self.v_leaders
        table = np.concatenate((fol, lead), axis=1).reshape(-1, len(cols))
        fmt = ["%d", "%.6f", "%d", "%d"] + ["%.10g"] * (len(cols) - 4)
        np.savetxt(path, table, delimiter=",", header=",".join(cols), comments="", fmt=fmt)
        return path

    @classmethod
    def load(cls, directory: str | Path) -> RunResult:
        """Read a result written by :meth:`save`."""
        path = Path(directory) / "timeseries.npz"
        if not path.exists():
            raise ConfigError(f"directory: no timeseries.npz in {directory}")
        with np.load(path, allow_pickle=False) as z:
            scenario = parse_scenario(tomllib.loads(str(z["scenario_toml"])))
            kwargs = {
                f.name: z[f.name] for f in fields(cls) if f.name in z.files and f.name not in ("status", "message")
            }
            return cls(
                scenario=scenario,
                status=RunStatus(str(z["status"])),
                message=str(z["message"]),
                info=json.loads(str(z["info_json"])),
                absent=tuple(json.loads(str(z["absent_json"]))) if "absent_json" in z.files else (),
                **kwargs,
            )
