"""A session's state as bytes and back: one `.npz` archive holding the numpy arrays and the
rest of the state as JSON text (no pickle: `np.load(allow_pickle=False)`), so a state from an
untrusted place cannot run code when it is loaded."""

from __future__ import annotations

import io
import json
from typing import Any

import numpy as np

from ..errors import FormatError

_JSON_KEY = "__state_json__"
_ARRAY_TAG = "__ndarray__"


def _encode(obj: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(obj, np.ndarray):
        if obj.dtype == object:
            raise FormatError("a session state may not hold object arrays")
        key = f"a{len(arrays)}"
        arrays[key] = obj
        return {_ARRAY_TAG: key}
    if isinstance(obj, dict):
        if _ARRAY_TAG in obj:
            raise FormatError(f"a session state may not use the key {_ARRAY_TAG!r}")
        return {str(k): _encode(v, arrays) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v, arrays) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise FormatError(f"a session state holds plain data only; found {type(obj).__name__}")


def _decode(obj: Any, arrays) -> Any:
    if isinstance(obj, dict):
        if set(obj) == {_ARRAY_TAG}:
            try:
                return np.asarray(arrays[obj[_ARRAY_TAG]])
            except KeyError:
                raise FormatError(f"session state refers to a missing array {obj[_ARRAY_TAG]!r}") from None
        return {k: _decode(v, arrays) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v, arrays) for v in obj]
    return obj


def dump_state(state: dict) -> bytes:
    """The state (JSON types and numpy arrays) as bytes: an npz archive with a JSON member."""
    arrays: dict[str, np.ndarray] = {}
    tree = _encode(state, arrays)
    text = json.dumps(tree, allow_nan=True, separators=(",", ":"))
    arrays[_JSON_KEY] = np.frombuffer(text.encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def load_state(blob: bytes) -> dict:
    """The state `dump_state` wrote; anything else is a FormatError."""
    try:
        with np.load(io.BytesIO(bytes(blob)), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as e:  # zip and npy parse errors come in several types
        raise FormatError(f"not a kinetrack session state ({e})") from None
    if _JSON_KEY not in arrays:
        raise FormatError("not a kinetrack session state (no JSON member)")
    try:
        tree = json.loads(arrays.pop(_JSON_KEY).tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise FormatError(f"session state JSON is damaged ({e})") from None
    if not isinstance(tree, dict):
        raise FormatError("session state JSON is not an object")
    return _decode(tree, arrays)
