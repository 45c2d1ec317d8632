"""The factory that picks a follower controller law from a scenario.

Imports go one way: ``base`` (the contract) <- ``law`` (the adaptive sliding-mode law) <- the
named variants (``ftag``, ``published``, ``baseline``) <- this module.
"""

from __future__ import annotations

from ..errors import ConfigError
from ..kinds import CONTROLLER_KINDS
from ..scenario import Scenario
from .base import Controller
from .baseline import BASELINE
from .ftag import FTAG
from .law import AdaptiveSlidingMode, LawVariant
from .published import PUBLISHED

__all__ = ["make_controller", "CONTROLLER_KINDS"]

_VARIANTS: dict[str, LawVariant] = {"ftag": FTAG, "published": PUBLISHED, "baseline": BASELINE}


def make_controller(scenario: Scenario, n: int, variant: LawVariant | None = None) -> Controller:
    """The controller named by ``scenario.controller.kind`` for ``n`` followers.

    Uses the scenario's gains, ``model.alpha``, ``model.g``, ``clock.dt`` and the fractional
    memory of ``numerics`` (``memory``, ``soe_tol``, horizon = the run's duration unless given).
    ``variant`` (a :class:`~fomuav_link.control.law.LawVariant`) replaces the named kind, for
    studies that switch single terms or signs (``bench/ablation.py``).
    """
    if not isinstance(n, int) or n < 1:
        raise ConfigError(f"n: the number of followers must be an integer >= 1, got {n!r}")
    kind = scenario.controller.kind
    if variant is None and kind not in CONTROLLER_KINDS:
        raise ConfigError(f"controller.kind: must be one of {CONTROLLER_KINDS}, got {kind!r}")
    return AdaptiveSlidingMode(
        variant if variant is not None else _VARIANTS[kind],
        scenario.controller,
        n=n,
        alpha=scenario.model.alpha,
        g=scenario.model.g,
        dt=scenario.clock.dt,
        memory=scenario.numerics.memory,
        tol=scenario.numerics.soe_tol,
        horizon=scenario.numerics.horizon(scenario.clock),
    )
