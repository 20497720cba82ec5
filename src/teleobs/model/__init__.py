"""Manipulator dynamics: the single place where ``M(q) a + C(q, v) v + g(q) = τ`` is written."""

from .base import DynamicsDerivatives, ManipulatorModel, driver_for
from .planar2r import Planar2R

__all__ = ["DynamicsDerivatives", "ManipulatorModel", "Planar2R", "driver_for"]
