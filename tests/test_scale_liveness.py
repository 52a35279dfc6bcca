"""A dead worker's patients move at once, not after the lease TTL: the survivor's liveness probe
gets "no responders" from the NATS server as soon as the dead process's connection is gone. A
worker that is alive but gets no CPU (SIGSTOP) keeps its patients. The lease TTL here is 60 s,
so only the probe can explain a hand-over within seconds."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("nats", reason="nats-py not installed")

from kinetrack.serve.bus import ChunkReady
from kinetrack.serve.bus_nats import PROBE_TIMEOUT_S, NatsBus

pytestmark = pytest.mark.slow  # a worker subprocess, ~10 s

TTL_S = 60.0
PATIENTS = [f"p{i}" for i in range(6)]

PEER = """
import json, sys, time
from kinetrack.serve.bus_nats import NatsBus
bus = NatsBus(sys.argv[1], worker_id="peer", lease_ttl_s=float(sys.argv[2]))
bus.consume(lambda msg: None)
while True:
    print(json.dumps(sorted(bus.patient_ids.get(t, t) for t in bus.owned)), flush=True)
    time.sleep(0.2)
"""


def wait_for(cond, timeout_s: float) -> float | None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if cond():
            return time.monotonic() - t0
        time.sleep(0.05)
    return None


def owned(bus: NatsBus) -> set[str]:
    return {bus.patient_ids.get(t, t) for t in list(bus.owned)}


def test_dead_worker_patients_move_before_the_ttl_and_a_stopped_one_keeps_them(nats_url):
    ingest = NatsBus(nats_url, worker_id="ingest", lease_ttl_s=TTL_S)  # creates the buckets: TTL 60 s
    assert ingest.lease_ttl_s == TTL_S
    for pid in PATIENTS:  # registers each patient in kt_patients
        ingest.publish(ChunkReady(f"d-{pid}", "s1", pid, 0, 0, b"x", time.monotonic()))
    peer = subprocess.Popen(
        [sys.executable, "-c", PEER, nats_url, str(TTL_S)],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    survivor = None
    try:
        # The peer starts alone and takes every patient.
        assert wait_for(lambda: len(json.loads(peer.stdout.readline())) == len(PATIENTS), 30) is not None
        survivor = NatsBus(nats_url, worker_id="survivor", lease_ttl_s=TTL_S)
        survivor.consume(lambda msg: None)
        # The peer gives back its surplus (ceil(6 / 2) each).
        assert wait_for(lambda: len(owned(survivor)) == len(PATIENTS) // 2, 30) is not None
        mine = owned(survivor)

        # Starved, not dead: stopped for longer than a probe may wait, it keeps its patients.
        peer.send_signal(signal.SIGSTOP)
        time.sleep(PROBE_TIMEOUT_S * 2 + 1.0)
        assert owned(survivor) == mine
        assert survivor.reaped == 0
        peer.send_signal(signal.SIGCONT)
        time.sleep(1.0)
        assert owned(survivor) == mine

        # Dead: every patient moves to the survivor long before the 60-s TTL.
        peer.kill()
        peer.wait(10)
        took_s = wait_for(lambda: owned(survivor) == set(PATIENTS), 15)
        assert took_s is not None, f"survivor owns {sorted(owned(survivor))} 15 s after the kill"
        print(f"patients moved {took_s:.2f} s after the kill (TTL {TTL_S:.0f} s)")
        assert survivor.reaped == len(PATIENTS) - len(mine)
        assert set(survivor.owners().values()) == {"survivor"}
    finally:
        if peer.poll() is None:
            peer.send_signal(signal.SIGCONT)
            peer.kill()
            peer.wait(10)
        if survivor is not None:
            survivor.close()
        ingest.close()
