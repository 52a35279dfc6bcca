"""Throughput of the thesis attitude filter: the Rust core in one batch and streamed in chunks,
against the pure-Python port of ``process_data.m`` (run on a smaller slice and expressed as
samples/s). Records are flat dicts for ``kinetrack bench core``; nothing here asserts a timing."""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from .. import _core
from ..constants import GRAVITY_M_S2
from .matlab_port import run_port

G_M_S2 = GRAVITY_M_S2  # kinetrack.constants


def synthetic(n_samples: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Irregular ≈30 Hz ticks; rest, rotation and shaking alternate so every branch runs."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.integers(12, 23, n_samples)) / 512.0
    phase = (np.arange(n_samples) // 600) % 3
    gyr = rng.normal(0.0, 0.003, (n_samples, 3))
    gyr[phase == 1] += [0.4, -0.3, 0.6]
    acc = np.tile([0.0, 0.0, G_M_S2], (n_samples, 1)) + rng.normal(0.0, 0.02, (n_samples, 3))
    acc[phase == 2] += rng.normal(0.0, 1.5, (int(np.sum(phase == 2)), 3))
    return t, gyr, acc


def _rate(n: int, seconds: float) -> float:
    return n / seconds if seconds > 0 else float("inf")


def _record(trial: str, method: str, value: float) -> dict:
    return {
        "dataset": "synthetic",
        "trial": trial,
        "method": method,
        "metric": "throughput_samples_per_s",
        "value": float(value),
        "unit": "samples/s",
    }


def measure(n_samples: int = 1_000_000, chunk: int = 1024, port_samples: int = 20_000, repeats: int = 3) -> list[dict]:
    t, gyr, acc = synthetic(n_samples)
    trial = f"n={n_samples}"
    records = []
    for variant in ("published", "fixed"):
        best = min(_timed(lambda: _core.ThesisFilter(variant).run(t, acc, gyr)) for _ in range(repeats))
        records.append(_record(trial, f"thesis-{variant}-rust-batch", _rate(n_samples, best)))

        def chunked() -> None:
            f = _core.ThesisFilter(variant)
            for i in range(0, n_samples, chunk):
                f.run(t[i : i + chunk], acc[i : i + chunk], gyr[i : i + chunk])

        best = min(_timed(chunked) for _ in range(repeats))
        records.append(_record(trial, f"thesis-{variant}-rust-chunks-{chunk}", _rate(n_samples, best)))
    m = min(port_samples, n_samples)
    seconds = _timed(lambda: run_port(t[:m], acc[:m], gyr[:m]))
    records.append(_record(f"n={m}", "thesis-published-python-port", _rate(m, seconds)))
    return records


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--samples", type=int, default=1_000_000, help="synthetic samples")
    parser.add_argument("--chunk", type=int, default=1024, help="samples per streamed chunk")
    parser.add_argument("--port-samples", type=int, default=20_000, help="samples given to the pure-Python port")
    parser.add_argument("--out", help="write the records as JSON here")


def run(args: argparse.Namespace) -> int:
    records = measure(args.samples, args.chunk, args.port_samples)
    for r in records:
        print(f"{r['method']:<40} {r['trial']:<12} {r['value']:>14,.0f} {r['unit']}")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump(records, fh, indent=2)
    return 0
