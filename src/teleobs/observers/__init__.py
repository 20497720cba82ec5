"""Force observers: each estimates one arm's external force from position samples alone."""

from .base import ForceEstimate, ForceObserver, Measurement
from .checks import check_observer
from .eaob import DISCRETISATIONS, EaobSettings, EaobState, ExtendedActiveObserver
from .nicosia import NicosiaObserver, NicosiaSettings, NicosiaState, damped_inverse_transpose

OBSERVERS = {"eaob": ExtendedActiveObserver, "nicosia": NicosiaObserver}

__all__ = [
    "DISCRETISATIONS", "OBSERVERS", "EaobSettings", "EaobState", "ExtendedActiveObserver",
    "ForceEstimate", "ForceObserver", "Measurement", "NicosiaObserver", "NicosiaSettings",
    "NicosiaState", "check_observer", "damped_inverse_transpose",
]
