"""kinetrack.sim: motion scenarios with ground truth, sensor and firmware models.

    from kinetrack.sim import simulate, scenario, SCENARIOS
    stream = simulate("walking", device="thesis-nelson2005", seed=0)

See docs/simulator.md for the models and their assumptions.
"""

from .device import load_profile_dict, simulate
from .motion import LABELS, Motion, sample
from .scenarios import SCENARIOS, scenario
from .stream import DeviceStream, SavedTruth, load_truth

__all__ = [
    "LABELS",
    "SCENARIOS",
    "DeviceStream",
    "Motion",
    "SavedTruth",
    "load_profile_dict",
    "load_truth",
    "sample",
    "scenario",
    "simulate",
]
