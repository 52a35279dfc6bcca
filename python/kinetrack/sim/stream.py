"""`DeviceStream`: what a simulated device sent, with the truth behind it."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError
from ..formats import DEFAULT_FORMAT
from .motion import Motion


@dataclass
class DeviceStream:
    """Packets of one simulated device.

    - `ticks` (M,) uint16: the 512 Hz sleep counter latched at send time (wraps every 128 s).
    - `data` (M,9) uint16: counts in packet field order (Table 5.1 without tick and sync).
    - `time_s` (M,): host time = unwrapped tick / tick_hz (what a decoder computes).
    - `sample_time_s` (M,9): true instant of each field (mid-time of its integration window).
    - `send_time_s` / `send_end_s` (M,): true time the first byte starts / the last byte ends,
      for an emulator that paces the bytes.
    - `truth`: arrays at the packet instants `truth["time_s"]` (= `send_time_s`): quat,
      gyr_rad_s, acc_m_s2, acc_earth_m_s2, vel_m_s, pos_m, labels, temp_c (true temperatures,
      one per temperature channel), gyr_bias_rad_s (what the nominal profile reads at zero rate).
    - `params`: the true calibration — `true_profile` (a device profile dict that decodes the
      noise-free counts to the truth), `sensor` (drawn non-idealities), `clock`, `timing`.
    - `events`: the scenario's events (times on the true time axis).
    - `wire_format`: the profile's (a `kinetrack.formats` entry, which says how the clock is
      latched and how wide it is). For `imu28` the device clock is the 32-bit µs timestamp:
      `ticks` (M,) uint32 latched at each sample's instant, `time_s` = unwrapped µs / 1e6;
      `seq` (M,) uint16 the frame counter; `sensor_id` the IMU on the link; `data` holds the
      seven int16 words as offset-binary counts (`words` gives them as sent). For `wt901` the
      clock is the sample index (`time_s` = index / rate) and `angle` (M, 3) int16 holds the
      roll, pitch, yaw words the device's own attitude output sends (from the true attitude).
    """

    device: str
    profile: dict[str, Any]
    ticks: np.ndarray
    data: np.ndarray
    time_s: np.ndarray
    sample_time_s: np.ndarray
    send_time_s: np.ndarray
    send_end_s: np.ndarray
    truth: dict[str, np.ndarray]
    params: dict[str, Any]
    events: list[dict[str, Any]] = field(default_factory=list)
    motion: Motion | None = field(default=None, repr=False)
    seed: int = 0
    wire_format: str = DEFAULT_FORMAT
    seq: np.ndarray | None = None
    sensor_id: int = 0
    angle: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ticks)

    @property
    def words(self) -> np.ndarray:
        """(M, words) the sample words the device puts on the wire (its wire format's `raw_*`
        words: `kinetrack.formats`)."""
        from ..formats import wire_format

        return wire_format(self.wire_format).words_from_counts(self.data)

    @property
    def scenario(self) -> str:
        return self.motion.name if self.motion is not None else "?"

    def iter_frames(self) -> Iterator[tuple[int, np.ndarray]]:
        """(tick, data (9,) uint16) per packet, in send order."""
        for k in range(len(self.ticks)):
            yield int(self.ticks[k]), self.data[k]

    def save_truth(self, path: str | Path) -> tuple[Path, Path]:
        """Write `<stem>.npz` (arrays: packets and truth) and `<stem>.json` (device, seed,
        scenario, params, events). Returns both paths."""
        path = Path(path)
        stem = path.with_suffix("") if path.suffix in (".npz", ".json") else path
        npz, meta = stem.with_suffix(".npz"), stem.with_suffix(".json")
        arrays = {
            "ticks": self.ticks,
            "data": self.data,
            "time_s": self.time_s,
            "sample_time_s": self.sample_time_s,
            "send_time_s": self.send_time_s,
            "send_end_s": self.send_end_s,
        }
        if self.seq is not None:
            arrays["seq"] = self.seq
        arrays.update({f"truth_{k}": np.asarray(v) for k, v in self.truth.items()})
        np.savez_compressed(npz, **arrays)
        doc = {
            "format": "kinetrack-sim-truth",
            "version": 1,
            "device": self.device,
            "wire_format": self.wire_format,
            "sensor_id": self.sensor_id,
            "scenario": self.scenario,
            "scenario_options": self.motion.options if self.motion is not None else {},
            "seed": self.seed,
            "packets": len(self),
            "arrays": sorted(arrays),
            "params": self.params,
            "events": self.events,
        }
        meta.write_text(json.dumps(doc, indent=1, default=_jsonable))
        return npz, meta


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


@dataclass
class SavedTruth:
    """What `DeviceStream.save_truth` wrote, read back: the packet arrays, `truth` (the same
    keys as `DeviceStream.truth`) and `meta` (device, scenario, seed, params, events)."""

    ticks: np.ndarray
    data: np.ndarray
    time_s: np.ndarray
    sample_time_s: np.ndarray
    send_time_s: np.ndarray
    send_end_s: np.ndarray
    truth: dict[str, np.ndarray]
    meta: dict[str, Any]
    seq: np.ndarray | None = None

    @property
    def wire_format(self) -> str:
        return str(self.meta.get("wire_format", DEFAULT_FORMAT))

    @property
    def params(self) -> dict[str, Any]:
        return self.meta["params"]

    @property
    def events(self) -> list[dict[str, Any]]:
        return self.meta["events"]

    def __len__(self) -> int:
        return len(self.ticks)


def _truth_files(path: Path) -> tuple[Path, Path]:
    if path.is_dir():
        if (path / "truth.npz").is_file():
            path = path / "truth.npz"
        else:
            found = [q for q in sorted(path.glob("*.npz")) if q.with_suffix(".json").is_file()]
            if len(found) != 1:
                raise FormatError(f"{path}: expected one simulator truth (.npz + .json), found {len(found)}")
            path = found[0]
    stem = path.with_suffix("") if path.suffix in (".npz", ".json") else path
    return stem.with_suffix(".npz"), stem.with_suffix(".json")


def load_truth(path: str | Path) -> SavedTruth:
    """Read what `save_truth` wrote (give either file, the stem, or a directory holding
    `truth.npz`/`truth.json`)."""
    npz, meta_path = _truth_files(Path(path))
    for f in (npz, meta_path):
        if not f.is_file():
            raise FormatError(f"{f}: simulator truth file not found")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as exc:
        raise FormatError(f"{meta_path}: not valid JSON ({exc})") from None
    if meta.get("format") != "kinetrack-sim-truth" or meta.get("version") != 1:
        raise FormatError(f"{meta_path}: not a kinetrack-sim-truth version 1 file")
    try:
        with np.load(npz, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise FormatError(f"{npz}: unreadable or truncated ({exc})") from None
    missing = [k for k in meta.get("arrays", []) if k not in arrays]
    if missing:
        raise FormatError(f"{npz}: missing arrays {missing}")
    truth = {k[len("truth_") :]: v for k, v in arrays.items() if k.startswith("truth_")}
    return SavedTruth(
        ticks=arrays["ticks"],
        data=arrays["data"],
        time_s=arrays["time_s"],
        sample_time_s=arrays["sample_time_s"],
        send_time_s=arrays["send_time_s"],
        send_end_s=arrays["send_end_s"],
        truth=truth,
        meta=meta,
        seq=arrays.get("seq"),
    )
