"""The streaming session: one device's stream through decode → calibrate → estimate →
analyse → rules. `record`, `process`, `report`, `demo` and the server all drive it.

    s = Session(profile="thesis-nelson2005", settings=SessionSettings(placement="lower_back"))
    out = s.feed_bytes(chunk)          # or s.feed_samples(time_s, acc_m_s2, gyr_rad_s)
    out = s.finish()
    blob = dump_state(s.get_state()); s2 = Session.from_state(load_state(blob))
"""

from __future__ import annotations

from .output import ActivityPiece, SampleBlock, SessionOutput
from .session import Session
from .settings import SessionSettings
from .state_io import dump_state, load_state

__all__ = ["ActivityPiece", "SampleBlock", "Session", "SessionOutput", "SessionSettings", "dump_state", "load_state"]
