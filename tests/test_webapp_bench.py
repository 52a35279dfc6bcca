"""`kinetrack bench webapp`'s latency breakdown: each drawn message's instants are split into
stages that add up to its newest sample's delay, matched to the gateway upload that carried it."""

from __future__ import annotations

import numpy as np

from kinetrack.bench.webapp import STAGES, breakdown


def test_stages_add_up_and_each_sample_gets_the_upload_that_carried_it():
    # Uploads every 0.2 s (newest sample's instant, sent 10 ms later, answered 30 ms later), unix s.
    sends = [(t, t + 0.010, t + 0.030) for t in (100.0, 100.2, 100.4)]
    # Page rows, unix ms: taken, arrived, analysis began, session done, pushed, in the page, drawn.
    rows = [
        [100_150.0, 100_215.0, 100_240.0, 100_241.5, 100_250.0, 100_270.0, 100_285.0],  # in the 100.2 upload
        [100_400.4, 100_418.0, 100_430.0, 100_431.0, 100_440.0, 100_460.0, 100_472.0],  # 100.4 (ms rounding)
        [100_500.0, 100_515.0, 100_520.0, 100_521.0, 100_530.0, 100_540.0, 100_550.0],  # after every upload: left out
        [100_390.0, None, 100_430.0, 100_431.0, 100_440.0, 100_460.0, 100_472.0],  # an instant missing: left out
    ]
    b = breakdown(rows, sends)
    assert len(b["total"]) == 2
    np.testing.assert_allclose(b["chunk_wait"], [210.0 - 150.0, 410.0 - 400.4])
    np.testing.assert_allclose(b["upload"], [5.0, 8.0])
    np.testing.assert_allclose(b["session"], [1.5, 1.0])
    np.testing.assert_allclose(b["upload_answered"], [20.0, 20.0], atol=1e-6)
    total = sum(b[name] for name, _, _ in STAGES)
    np.testing.assert_allclose(total, b["total"])
    np.testing.assert_allclose(b["total"], [135.0, 71.6])
    assert breakdown([], sends) == {} and breakdown(rows, []) == {}
