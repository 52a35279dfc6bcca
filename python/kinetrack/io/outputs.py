"""Where a command may write: never over its inputs.

Every command resolves its output paths through `output_file` / `output_dir` with the
recordings it reads, and an output that is, or lies inside, one of a recording's own files is
refused with a message (a recording's files are the truth; `raw.bin` is written by `record`
alone and opened read-only everywhere else, see `open_raw`). The same helpers turn "an existing
directory where a file goes", "an existing file where a folder goes" and an unwritable folder
into one-line errors before any work is done.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import BinaryIO

from ..errors import KinetrackError

# A recording's own files (see io/recording.py); samples.parquet may be rebuilt by `decode` only.
RECORDING_FILES = ("raw.bin", "events.jsonl", "meta.json", "samples.parquet", "manifest.json")


class OutputError(KinetrackError):
    """An output path that would overwrite an input or cannot be written."""


def _resolve(p) -> Path:
    return Path(os.path.abspath(os.path.expanduser(str(p))))


def _protected(inputs: Iterable, allow: Iterable[str]) -> list[Path]:
    allow = set(allow)
    out = []
    for rec in inputs:
        if rec is None:
            continue
        rec = _resolve(rec)
        if rec.is_dir():
            out += [rec / n for n in RECORDING_FILES if n not in allow]
        else:
            out.append(rec)  # an input file (e.g. an .npz)
    return out


def _refuse_inputs(target: Path, inputs: Iterable, allow: Iterable[str]) -> None:
    for p in _protected(inputs, allow):
        real_p, real_t = Path(os.path.realpath(p)), Path(os.path.realpath(target))
        if real_t == real_p:
            raise OutputError(
                f"output {target} is the input file {p}; choose another output path (nothing was written)"
            )
        if real_t.is_relative_to(real_p):
            raise OutputError(f"output {target} lies inside the input {p}; choose another output path")


def _writable(folder: Path, what: Path) -> None:
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {what}: folder {folder} is not writable (check its permissions)")


def output_file(path, inputs: Iterable = (), allow: Iterable[str] = ()) -> Path:
    """A file output: not an input, not an existing directory, in a writable existing folder."""
    target = _resolve(path)
    _refuse_inputs(target, inputs, allow)
    if target.is_dir():
        raise OutputError(f"output {path} is an existing directory; give a file name")
    if not target.parent.is_dir():
        raise OutputError(f"output folder {target.parent} does not exist")
    _writable(target.parent, target)
    return Path(path)


def output_dir(path, inputs: Iterable = (), create: bool = True) -> Path:
    """A folder output: not an input file, not an existing file; created (with parents) if
    missing; writable."""
    target = _resolve(path)
    _refuse_inputs(target, inputs, ())
    if target.exists() and not target.is_dir():
        raise OutputError(f"output {path} is an existing file; give a directory")
    if create:
        parent = target
        while not parent.exists():
            parent = parent.parent
        _writable(parent, target)
        target.mkdir(parents=True, exist_ok=True)
    _writable(target, target)
    return Path(path)


def open_raw(path) -> BinaryIO:
    """A recording's raw.bin for reading: read-only, whatever the caller does with it."""
    return open(path, "rb")
