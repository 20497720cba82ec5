"""Network profiles (``channel.profile``): each a documented set of `Link` values, the same in both
directions; any ``channel.*`` key set in a scenario overrides its profile's value.

Delays are one way, jitter a half-width (``uniform``), loss a probability.
"""

from __future__ import annotations

from typing import Any

#: profile -> (one line on what it stands for, its channel keys)
PROFILES: dict[str, tuple[str, dict[str, Any]]] = {
    "ideal": ("the paper's channel: everything arrives unchanged in the same sample", {}),
    "lan": ("a local network", {"delay": 0.5e-3, "jitter": 0.1e-3}),
    "metro": ("a city-wide link", {"delay": 5e-3, "jitter": 1e-3, "loss": 0.001}),
    "continental": ("across a continent", {"delay": 25e-3, "jitter": 5e-3, "loss": 0.005}),
    "intercontinental": ("between continents (about 100 ms round trip)",
                         {"delay": 50e-3, "jitter": 10e-3, "loss": 0.01}),
    "geo": ("a geostationary satellite hop", {"delay": 250e-3, "jitter": 20e-3, "loss": 0.02}),
    "lossy-wifi": ("a congested wireless hop: bursts of 3 lost packets, reordering",
                   {"delay": 5e-3, "jitter": 5e-3, "loss": 0.05,
                    "loss_model": "gilbert-elliott", "burst_length": 3.0, "order": "allow"}),
    "stress": ("a bad long-haul link: 50 ± 25 ms, 10% loss in bursts",
               {"delay": 50e-3, "jitter": 25e-3, "loss": 0.10, "loss_model": "gilbert-elliott",
                "burst_length": 4.0}),
    "rs2009-max": ("the extreme of Rodríguez-Seda, Lee and Spong, IEEE T-RO 25(6), 2009: 544 ms "
                   "one way, 50% loss", {"delay": 0.544, "loss": 0.5}),
}

__all__ = ["PROFILES"]
