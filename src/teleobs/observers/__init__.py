"""Force observers: each estimates one arm's external force from position samples alone.

`OBSERVERS` is the registry (``observer`` key): each entry is a class with the protocol of
`base.ForceObserver` and ``from_scenario(sc, model, side, sign)``. Adding an observer is its
module, its entry here and its section of scenario keys (`scenarios.config`); for the
compiled engine too, its branch in `simulation.compiled` (CONTRIBUTING.md).
"""

from typing import Any

from .base import ForceEstimate, ForceObserver, Measurement
from .cartesian import damped_inverse_transpose
from .checks import check_observer
from .eaob import (
    DISCRETISATIONS,
    EaobSettings,
    EaobState,
    ExtendedActiveObserver,
    gate_threshold,
)
from .eso import EsoObserver, EsoSettings, EsoState
from .momentum import MomentumObserver, MomentumSettings, MomentumState
from .nicosia import NicosiaObserver, NicosiaSettings, NicosiaState
from .sta import StaObserver, StaSettings, StaState
from .ukf import UkfSettings, UkfState, UnscentedEaob

OBSERVERS: dict[str, Any] = {"eaob": ExtendedActiveObserver, "nicosia": NicosiaObserver,
                             "eso": EsoObserver, "momentum": MomentumObserver,
                             "sta": StaObserver, "eaob-ukf": UnscentedEaob}

__all__ = [
    "DISCRETISATIONS", "OBSERVERS", "EaobSettings", "EaobState", "EsoObserver", "EsoSettings",
    "EsoState", "ExtendedActiveObserver",
    "ForceEstimate", "ForceObserver", "Measurement", "MomentumObserver", "MomentumSettings",
    "MomentumState", "NicosiaObserver", "NicosiaSettings", "NicosiaState", "StaObserver",
    "StaSettings", "StaState", "UkfSettings", "UkfState", "UnscentedEaob", "check_observer",
    "damped_inverse_transpose", "gate_threshold",
]
