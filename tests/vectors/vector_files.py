"""What the golden-vector builders (`tests/vectors/<format>/make_vectors.py`) share: the
counters dict of a vector (every byte accounted for) and writing `<name>.hex` /
`<name>.expected.json`. Plain Python only: the builders stay independent of kinetrack's code,
so the vectors check the decoders rather than repeat them."""

from __future__ import annotations

import json
from pathlib import Path


def counters(names: tuple[str, ...], frame_len: int, n_bytes: int, frames: int, **given: int) -> dict[str, int]:
    """The decoder's counters `names` (all 0 but those `given`), checking that every byte is in a
    frame or skipped."""
    unknown = set(given) - set(names)
    assert not unknown, f"not a counter: {sorted(unknown)}"
    s = dict.fromkeys(names, 0)
    s.update(given, bytes_in=n_bytes, frames=frames)
    assert s["bytes_in"] == frame_len * frames + s["bytes_skipped"], "every byte accounted for"
    return s


def to_hex(data: bytes, per_line: int) -> str:
    return "\n".join(" ".join(f"{x:02X}" for x in data[i : i + per_line]) for i in range(0, len(data), per_line)) + "\n"


def write_vectors(here: Path, vectors: list, frame_len: int) -> None:
    """`(name, description, bytes, expected frames, counters)` → `<name>.hex` (one frame a line
    from offset 0) and `<name>.expected.json`."""
    for name, description, data, frames, st in vectors:
        header = f"# {name}: {description}\n# {len(data)} bytes, {frame_len} per line from offset 0.\n"
        (here / f"{name}.hex").write_text(header + to_hex(data, frame_len))
        doc = {"name": name, "description": description, "frames": frames, "stats": st}
        (here / f"{name}.expected.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {len(vectors)} vectors to {here}")
