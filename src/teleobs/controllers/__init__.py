"""Controllers: they see estimates and delivered packets only, never a true force."""

from .master_force import MasterForceController, MasterGains, MasterState
from .slave_position import SlaveGains, SlavePositionController

__all__ = ["MasterForceController", "MasterGains", "MasterState", "SlaveGains",
           "SlavePositionController"]
