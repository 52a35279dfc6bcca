"""A recording's samples chunk by chunk, so work on a week-long file needs one chunk of memory.

The table comes from samples.parquet when it is complete (row batches), otherwise straight from
raw.bin through the decoder (a crashed or never-decoded recording), exactly as `read_recording`
would build it — just never all at once. A table whose manifest entry or page checksums do not
verify is not used: the samples then come from raw.bin.

`recording_qc` is the recording's QC as the bytes say it: the decoder's counters from decoding
raw.bin (framing errors, skipped bytes, gaps, tick outliers, dropped frames, appended garbage),
for finalised and unfinalised recordings alike, and the manifest check."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import FormatError
from .recording import (
    DECODE_CHUNK_BYTES,
    RAW,
    SAMPLES,
    _iter_decoded,
    check_raw,
    integrity,
    profile_from_meta,
    raw_shortfall,
    read_events,
    read_meta,
    table_metadata,
    truncation_message,
    wire_of,
)
from .recording_table import READ_OPTIONS, samples_table


def open_meta(path) -> tuple[dict, int]:
    """The recording's meta (validated) and the size of its raw bytes."""
    path = Path(path)
    meta = read_meta(path)
    return meta, check_raw(path, meta, read_events(path))


def expected_rows(path) -> int:
    """About how many samples the recording holds, for progress: the table's row count when
    meta.json has it for these raw bytes, else raw.bin's size over the format's frame size."""
    from .recording_wire import wire_format

    path = Path(path)
    meta, size = open_meta(path)
    info = meta.get("samples") if isinstance(meta.get("samples"), dict) else {}
    if isinstance(info.get("rows"), int) and info.get("raw_bytes") == size:
        return int(info["rows"])
    return max(1, size // max(1, int(wire_format(wire_of(meta)).frame_bytes)))


def iter_samples(path, chunk_rows: int = 65536, columns: list[str] | None = None) -> Iterator[pa.Table]:
    """Tables of at most `chunk_rows` rows (fewer at the end), in order."""
    path = Path(path)
    meta, size = open_meta(path)
    samples_file = path / SAMPLES
    check = integrity(path, meta, size)
    if check["samples_trusted"] and (check["manifest"]["status"] == "verified" or _readable(samples_file)):
        try:
            yield from _row_groups_in_chunks(samples_file, chunk_rows, columns)
        except (pa.ArrowInvalid, OSError) as exc:
            raise FormatError(
                f"{samples_file} is damaged ({' '.join(str(exc).split())}); "
                f"`kinetrack decode {path}` rebuilds it from {RAW}"
            ) from None
        return
    profile = profile_from_meta(meta)
    md = table_metadata(meta)
    for frames, _stats in _iter_decoded(path / RAW, DECODE_CHUNK_BYTES, wire_of(meta), profile):
        table = samples_table(frames, profile, md)
        for start in range(0, table.num_rows, chunk_rows):
            part = table.slice(start, chunk_rows)
            yield part.select(columns) if columns else part


def _readable(samples_file: Path) -> bool:
    """Every page of a table without a manifest entry passes its checksum (read once, page by
    page; only for recordings older than the manifest)."""
    try:
        pf = pq.ParquetFile(samples_file, pre_buffer=False, memory_map=False, **READ_OPTIONS)
        for rg in range(pf.num_row_groups):
            pf.read_row_group(rg, use_threads=False)
    except (pa.ArrowInvalid, OSError):
        return False
    return True


def recording_qc(path) -> dict:
    """{"decoder": counters from decoding raw.bin, "integrity": manifest check, "samples_source"}.
    Flat memory (one chunk of bytes); the bytes, not meta.json, are the source."""
    path = Path(path)
    meta, size = open_meta(path)
    check = integrity(path, meta, size)
    stats: dict = {}
    for _frames, final in _iter_decoded(path / RAW, DECODE_CHUNK_BYTES, wire_of(meta), profile_from_meta(meta)):
        if final is not None:
            stats = final
    recorded = meta.get("raw_bytes")
    if isinstance(recorded, int) and size > recorded:
        stats["bytes_after_finalise"] = size - recorded
    qc = {
        "decoder": {k: int(v) for k, v in stats.items()},
        "integrity": check["manifest"],
        "samples_source": SAMPLES if check["samples_trusted"] else f"{RAW} ({check['reason']})",
        "finalised": bool(meta.get("finalised")),
    }
    cut = raw_shortfall(path, meta, read_events(path))
    if cut is not None:
        qc["truncated"] = {**cut, "message": truncation_message(path, cut)}
    return qc


def _row_groups_in_chunks(samples_file: Path, chunk_rows: int, columns: list[str] | None) -> Iterator[pa.Table]:
    """Row group by row group, regrouped into `chunk_rows` tables. (`iter_batches` read ahead and
    its memory grew with the file: 155 → 244 MB over a day of thesis data, against a flat
    100 MB this way.)"""
    pf = pq.ParquetFile(samples_file, pre_buffer=False, memory_map=False, **READ_OPTIONS)
    pending: list[pa.Table] = []
    rows = 0
    for rg in range(pf.num_row_groups):
        table = pf.read_row_group(rg, columns=columns, use_threads=False)
        pending.append(table)
        rows += table.num_rows
        while rows >= chunk_rows:
            whole = pa.concat_tables(pending).combine_chunks()
            yield whole.slice(0, chunk_rows)
            rest = whole.slice(chunk_rows)
            pending, rows = ([rest] if rest.num_rows else []), rest.num_rows
    if rows:
        yield pa.concat_tables(pending).combine_chunks()
