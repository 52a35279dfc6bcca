"""Device profiles: load by name or path, apply to counts, update, save.

The JSON document is the profile; the Rust core parses and validates it (errors name the
field) and does every conversion. This class keeps the document, so fields the core does not
use (`_doc`, noise densities, the calibration history) survive `save`.
"""

from __future__ import annotations

import copy
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..errors import ProfileError

PROFILES_DIR = Path(__file__).resolve().parent / "profiles"
HISTORY_KEY = "calibration_history"


def builtin_profiles() -> list[str]:
    """Names of the profiles shipped in `kinetrack/calibrate/profiles/`."""
    return sorted(p.stem for p in PROFILES_DIR.glob("*.json"))


@dataclass(frozen=True)
class Calibrated:
    """Samples in SI units, one row per input row (see docs/profiles.md for the model)."""

    acc_m_s2: np.ndarray  # (N, 3) specific force, sensor frame
    gyr_rad_s: np.ndarray  # (N, 3) angular rate, sensor frame
    temp_c: np.ndarray  # (N, 3) temperature paired with gyro axis x, y, z
    clipped: np.ndarray  # (N, 9) bool per data field: on an ADC rail or beyond the sensor range
    acc_clipped: np.ndarray  # (N, 3) bool: clipped[:, channels.acc]
    gyr_clipped: np.ndarray  # (N, 3) bool: clipped[:, channels.gyr]

    def __len__(self) -> int:
        return len(self.acc_m_s2)


def _deep_merge(base: dict, updates: Mapping[str, Any]) -> dict:
    out = copy.deepcopy(base)
    for key, value in updates.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, Mapping):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


def _non_finite_path(value: Any, path: str = "") -> str | None:
    """Where a NaN/inf sits (Python's json reads them; JSON itself cannot carry them)."""
    if isinstance(value, float) and not np.isfinite(value):
        return path or "(top level)"
    items = value.items() if isinstance(value, Mapping) else enumerate(value) if isinstance(value, list) else ()
    for k, v in items:
        sub = f"{path}.{k}" if isinstance(k, str) and path else (k if isinstance(k, str) else f"{path}[{k}]")
        found = _non_finite_path(v, sub)
        if found:
            return found
    return None


class Profile:
    """A validated device profile. Immutable: updates return a new profile."""

    def __init__(self, doc: Mapping[str, Any], source: str | None = None):
        if not isinstance(doc, Mapping):
            self.source = source or "<profile>"
            raise ProfileError(f"device profile {self.source}: must be a JSON object; got {type(doc).__name__}")
        self.source = source or str(doc.get("name", "<profile>"))
        bad = _non_finite_path(_jsonable(dict(doc)))
        if bad:
            raise ProfileError(f"device profile {self.source}: field '{bad}' is not finite")
        try:
            text = json.dumps(_jsonable(dict(doc)), allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ProfileError(f"device profile {self.source}: not representable as JSON ({exc})") from None
        try:
            normalized = _core.calib_profile_normalize(text)
        except _core.CoreError as exc:
            raise ProfileError(f"device profile {self.source}: {exc}") from None
        self._json = normalized
        self._doc = json.loads(normalized)

    # -- reading ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self._doc["name"]

    @property
    def wire_format(self) -> str:
        return self._doc["wire_format"]

    @property
    def tick_hz(self) -> float:
        return float(self._doc["tick_hz"])

    @property
    def channels(self) -> dict[str, list[int]]:
        return {k: list(self._doc["channels"][k]) for k in ("acc", "gyr", "temp")}

    @property
    def history(self) -> list[dict]:
        """Calibration procedures that produced this profile, oldest first."""
        return copy.deepcopy(self._doc.get(HISTORY_KEY, []))

    def to_dict(self) -> dict:
        return copy.deepcopy(self._doc)

    def to_json(self) -> str:
        return json.dumps(self._doc, indent=2) + "\n"

    def __getitem__(self, key: str) -> Any:
        return copy.deepcopy(self._doc[key])

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Profile) and self._doc == other._doc

    def __repr__(self) -> str:
        return f"Profile({self.name!r}, wire_format={self.wire_format!r})"

    # -- using -----------------------------------------------------------------------------
    def apply(self, counts: Any) -> Calibrated:
        """Counts (N, 9) in the packet's data-field order → `Calibrated`."""
        out = _core.calib_apply(self._json, counts)
        clipped = out["clipped"]
        ch = self._doc["channels"]
        return Calibrated(
            acc_m_s2=out["acc_m_s2"],
            gyr_rad_s=out["gyr_rad_s"],
            temp_c=out["temp_c"],
            clipped=clipped,
            acc_clipped=clipped[:, ch["acc"]],
            gyr_clipped=clipped[:, ch["gyr"]],
        )

    def save(self, path: str | os.PathLike) -> Path:
        """Write the profile as JSON (atomically: a crash leaves the old file or the new one)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(self.to_json())
        os.replace(tmp, path)
        return path

    # -- updating --------------------------------------------------------------------------
    def with_updates(self, updates: Mapping[str, Any] | None = None, **fields: Any) -> Profile:
        """A copy with nested fields replaced, e.g. `with_updates({"acc": {"range_g": 2}}, name="x")`."""
        doc = _deep_merge(self._doc, _jsonable(dict(updates or {})))
        doc = _deep_merge(doc, _jsonable(fields))
        return Profile(doc, source=f"{self.source} (updated)")

    def with_acc_correction(self, offset_m_s2: Any, matrix: Any) -> Profile:
        """Fold `acc_true = matrix @ (acc − offset_m_s2)` (a fit on this profile's output) in."""
        return self._from_core(lambda: _core.calib_profile_with_acc_correction(self._json, offset_m_s2, matrix))

    def with_gyro_bias(
        self, bias_rad_s: Any, slope_rad_s_per_c: Any = None, curvature_rad_s_per_c2: Any = None
    ) -> Profile:
        """Remove a residual gyro bias (rad/s, optionally a polynomial of temperature about
        `gyr.temp_ref_c`) measured on this profile's output at rest."""
        return self._from_core(
            lambda: _core.calib_profile_with_gyro_bias(
                self._json, bias_rad_s, slope_rad_s_per_c, curvature_rad_s_per_c2
            )
        )

    def with_history(self, procedure: str, **report: Any) -> Profile:
        """A copy with a calibration record appended (procedure, UTC time, its numbers)."""
        entry = {"procedure": procedure, "time_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        entry.update(_jsonable(report))
        doc = copy.deepcopy(self._doc)
        doc.setdefault(HISTORY_KEY, []).append(entry)
        return Profile(doc, source=self.source)

    def _from_core(self, call) -> Profile:
        try:
            text = call()
        except _core.CoreError as exc:
            raise ProfileError(f"device profile {self.source}: {exc}") from None
        return Profile(json.loads(text), source=self.source)


def load_profile(name_or_path: str | os.PathLike | Profile | Mapping[str, Any]) -> Profile:
    """A built-in profile by name (`thesis-nelson2005`, ...), a JSON file, a dict or a Profile."""
    if isinstance(name_or_path, Profile):
        return name_or_path
    if isinstance(name_or_path, Mapping):
        return Profile(name_or_path)
    text = os.fspath(name_or_path)
    path = Path(text)
    looks_like_path = path.suffix == ".json" or os.sep in text or "/" in text
    if not looks_like_path:
        builtin = PROFILES_DIR / f"{text}.json"
        if not builtin.is_file():
            raise ProfileError(
                f"unknown device profile '{text}'; known: {', '.join(builtin_profiles())} "
                "(or give the path of a profile JSON file)"
            )
        path = builtin
    if not path.is_file():
        raise ProfileError(
            f"device profile file {path} does not exist; built-in profiles: {', '.join(builtin_profiles())}"
        )
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ProfileError(f"device profile {path} is not valid JSON: {exc}") from None
    except UnicodeDecodeError:
        raise ProfileError(f"device profile {path} is not a text file") from None
    return Profile(doc, source=str(path))
