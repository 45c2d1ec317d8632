"""Follower controllers (ftag, published, baseline), their parts, and the leaders.

See base.py for the contract, law.py for the law, and ftag.py for the
derivation of the corrected signs.
"""

from .adaptation import FractionalAdaptiveLaw
from .base import Controller, ControlOutput
from .baseline import BASELINE
from .factory import CONTROLLER_KINDS, make_controller
from .ftag import FTAG
from .law import AdaptiveSlidingMode, LawVariant
from .leaders import Leader, LeaderState, leaders_from_scenario, trajectory_position
from .published import PUBLISHED
from .rbf import RBFBasis, halton_centres
from .surface import SWITCHING_KINDS, SlidingSurface, sig, switch

__all__ = [
    "CONTROLLER_KINDS",
    "ControlOutput",
    "Controller",
    "make_controller",
    "LawVariant",
    "AdaptiveSlidingMode",
    "FTAG",
    "PUBLISHED",
    "BASELINE",
    "FractionalAdaptiveLaw",
    "SlidingSurface",
    "SWITCHING_KINDS",
    "sig",
    "switch",
    "RBFBasis",
    "halton_centres",
    "Leader",
    "LeaderState",
    "trajectory_position",
    "leaders_from_scenario",
]
