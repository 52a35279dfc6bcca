"""`kinetrack process` picks the navigation method by the recording's placement and says in QC
when the device cannot support it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinetrack.estimate import pipeline
from kinetrack.estimate.position import method_for
from kinetrack.estimate.qc import QC_FILE

DEVICE = "thesis-nelson2005"


@pytest.fixture(scope="module")
def walking_stream():
    from kinetrack.sim import scenario, simulate

    return simulate(scenario("walking", seed=2, walk_s=20.0), device=DEVICE, seed=2)


def _record(path, stream, placement):
    from kinetrack import _core
    from kinetrack.calibrate import load_profile
    from kinetrack.io.recording_writer import RecordingWriter

    wire = _core.encode_thesis(np.asarray(stream.ticks), np.asarray(stream.data))
    w = RecordingWriter(path, load_profile(DEVICE), port="test://simulated", placement=placement)
    for i in range(0, len(wire), 4096):
        w.write(wire[i : i + 4096])
    w.finalise()
    return path


def test_methods_by_placement():
    assert method_for("foot") == "zupt-stride"
    assert method_for("lower_back") == "step-heading"
    assert method_for(None) == method_for("wrist") == "double-integration"
    assert pipeline.choose_method("foot")["navigation"] == "zupt-stride"


@pytest.mark.slow
def test_trunk_recording_gets_step_and_heading(tmp_path, walking_stream):
    path = _record(tmp_path / "walk", walking_stream, "lower_back")
    pipeline.process_recording(path)
    nav = json.loads((path / QC_FILE).read_text())["navigation"]
    assert nav["method"] == "step-heading" and nav["status"] == "ok", nav
    assert nav["steps"] > 10 and nav["distance_walked_m"] > 5.0


@pytest.mark.slow
def test_foot_placement_on_the_thesis_device_is_refused_in_qc(tmp_path, walking_stream):
    path = _record(tmp_path / "foot", walking_stream, "foot")
    pipeline.process_recording(path)
    nav = json.loads((path / QC_FILE).read_text())["navigation"]
    assert nav["method"] == "zupt-stride" and nav["status"] == "unsupported"
    assert any("±8 g" in m for m in nav["messages"])
    assert "distance_walked_m" not in nav
