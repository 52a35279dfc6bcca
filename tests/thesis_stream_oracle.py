"""Independent oracle for the thesis stream tests: Table 5.1 encoded with numpy, and the
simulator's packets cut the way the emulator cuts them (by send time)."""

import numpy as np

from kinetrack.sim import simulate

DEVICE = "thesis-nelson2005"


def oracle_encode(ticks, data) -> bytes:
    a = np.empty((len(ticks), 11), dtype=">u2")
    a[:, 0] = ticks
    a[:, 1:10] = data
    a[:, 10] = 0xFFFF
    return a.tobytes()


def sent_packets(scenario: str, seed: int, duration_s: float):
    s = simulate(scenario, device=DEVICE, seed=seed)
    t = np.asarray(s.send_time_s)  # what the emulator paces and cuts by
    n = int(np.searchsorted(t - t[0], duration_s, side="left"))
    return np.asarray(s.ticks)[:n], np.asarray(s.data)[:n], t[:n]
