"""A recording's samples chunk by chunk, so work on a week-long file needs one chunk of memory.

The table comes from samples.parquet when it is complete (row batches), otherwise straight from
raw.bin through the decoder (a crashed or never-decoded recording), exactly as `read_recording`
would build it — just never all at once."""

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
    profile_from_meta,
    read_events,
    read_meta,
    table_metadata,
    wire_of,
)
from .recording_table import samples_table


def open_meta(path) -> tuple[dict, int]:
    """The recording's meta (validated) and the size of its raw bytes."""
    path = Path(path)
    meta = read_meta(path)
    return meta, check_raw(path, meta, read_events(path))


def iter_samples(path, chunk_rows: int = 65536, columns: list[str] | None = None) -> Iterator[pa.Table]:
    """Tables of at most `chunk_rows` rows (fewer at the end), in order."""
    path = Path(path)
    meta, size = open_meta(path)
    samples_file = path / SAMPLES
    info = meta.get("samples") or {}
    if samples_file.is_file() and info.get("raw_bytes") == size:
        try:
            yield from _row_groups_in_chunks(samples_file, chunk_rows, columns)
        except (pa.ArrowInvalid, OSError) as exc:
            raise FormatError(
                f"{samples_file} is truncated or not parquet ({' '.join(str(exc).split())}); "
                f"`kinetrack decode {path}` rebuilds it from {RAW}"
            ) from None
        return
    profile = profile_from_meta(meta)
    md = table_metadata(meta)
    for frames, _stats in _iter_decoded(path / RAW, DECODE_CHUNK_BYTES, wire_of(meta)):
        table = samples_table(frames, profile, md)
        for start in range(0, table.num_rows, chunk_rows):
            part = table.slice(start, chunk_rows)
            yield part.select(columns) if columns else part


def _row_groups_in_chunks(samples_file: Path, chunk_rows: int, columns: list[str] | None) -> Iterator[pa.Table]:
    """Row group by row group, regrouped into `chunk_rows` tables. (`iter_batches` read ahead and
    its memory grew with the file: 155 → 244 MB over a day of thesis data, against a flat
    100 MB this way.)"""
    pf = pq.ParquetFile(samples_file, pre_buffer=False, memory_map=False)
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
