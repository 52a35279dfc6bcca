"""`iter_samples` hands out a recording in chunks that together are exactly the whole table,
whether the table comes from samples.parquet (regrouped row groups) or from raw.bin."""

import numpy as np
import pyarrow as pa
import pytest

from kinetrack import _core
from kinetrack.calibrate import load_profile
from kinetrack.io.recording import RAW, SAMPLES, read_recording
from kinetrack.io.recording_chunks import iter_samples
from kinetrack.io.recording_writer import RecordingWriter
from kinetrack.sim import simulate


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    stream = simulate("rest", device="thesis-nelson2005", seed=2)
    path = tmp_path_factory.mktemp("chunks") / "rec"
    writer = RecordingWriter(path, load_profile("thesis-nelson2005"), port="test")
    buf = _core.encode_thesis(np.asarray(stream.ticks), np.asarray(stream.data))
    for i in range(0, len(buf), 997):  # odd chunks: row groups of uneven sizes
        writer.write(buf[i : i + 997])
    writer.finalise()
    return path


@pytest.mark.parametrize("chunk_rows", [1, 97, 4096, 10**7])
def test_chunks_concatenate_to_the_whole_table(recording, chunk_rows):
    whole = read_recording(recording).samples
    parts = list(iter_samples(recording, chunk_rows))
    assert all(p.num_rows == chunk_rows for p in parts[:-1]) and 0 < parts[-1].num_rows <= chunk_rows
    assert pa.concat_tables(parts).equals(whole)


def test_without_a_table_the_chunks_come_from_the_raw_bytes(recording, tmp_path):
    import shutil

    copy = tmp_path / "rec"
    shutil.copytree(recording, copy)
    (copy / SAMPLES).unlink()
    whole = read_recording(recording).samples
    got = pa.concat_tables(list(iter_samples(copy, 500)))
    assert got.num_rows == whole.num_rows
    assert np.array_equal(got.column("time_s").to_numpy(), whole.column("time_s").to_numpy())
    assert (copy / RAW).stat().st_size == (recording / RAW).stat().st_size
