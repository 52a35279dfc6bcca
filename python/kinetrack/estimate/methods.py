"""The registry of estimation methods and sensor placements, as data: which orientation and
position methods exist, what each needs, and which one a placement gets by default. The CLI
(argparse choices), the pipeline, the session settings and the benchmarks read these tables;
code elsewhere asks an entry (`orientation_method(name)`, `position_method(name)`,
`placement(name)`) instead of comparing method names.

Adding a method: an entry here (its runner or its properties), its core implementation and
binding (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import KinetrackError


def _lookup(table: dict, name: str, what: str, hint: str = "known:"):
    """`table[name]`, or an error naming `what` and the known names."""
    try:
        return table[name]
    except (KeyError, TypeError):
        raise KinetrackError(f"unknown {what} {name!r}; {hint} {', '.join(table)}") from None


# -- orientation ---------------------------------------------------------------------------


def _kinetrack(time_s, acc_m_s2, gyr_rad_s, **params):
    from .. import _core

    return _core.KinetrackFilter(**params).run(time_s, acc_m_s2, gyr_rad_s)


def _smoother(time_s, acc_m_s2, gyr_rad_s, **params):
    from .. import _core

    return _core.smooth_orientation(time_s, acc_m_s2, gyr_rad_s, **params)


def _mahony(time_s, acc_m_s2, gyr_rad_s, **params):
    from .. import _core

    return _core.MahonyFilter(**params).run(time_s, acc_m_s2, gyr_rad_s)


def _madgwick(time_s, acc_m_s2, gyr_rad_s, **params):
    from .. import _core

    return _core.MadgwickFilter(**params).run(time_s, acc_m_s2, gyr_rad_s)


@dataclass(frozen=True)
class OrientationMethod:
    name: str
    #: Uses only past samples (can run live); an offline method sees the whole recording.
    causal: bool
    #: (time_s, acc_m_s2, gyr_rad_s, **params) → {quat, gyr_bias_rad_s, rest, inclination_std_rad}.
    run: Callable[..., dict[str, Any]]
    doc: str
    #: Takes the device's ranges and a latency (`orientation.device_params`, `latency_s`).
    device_params: bool = False
    #: Its name in benchmark records (`bench orientation`).
    record_name: str = ""


ORIENTATION_METHODS: dict[str, OrientationMethod] = {
    m.name: m
    for m in (
        OrientationMethod(
            "kinetrack", True, _kinetrack, "kinetrack's causal filter (rest-aware, bias-estimating)", True, "kinetrack"
        ),
        OrientationMethod(
            "smoother", False, _smoother, "the offline forward-backward smoother", True, "kinetrack_smoother"
        ),
        OrientationMethod("mahony", True, _mahony, "Mahony complementary filter (baseline)", False, "kinetrack_mahony"),
        OrientationMethod(
            "madgwick", True, _madgwick, "Madgwick gradient-descent filter (baseline)", False, "kinetrack_madgwick"
        ),
    )
}
DEFAULT_CAUSAL_ORIENTATION = "kinetrack"
DEFAULT_OFFLINE_ORIENTATION = "smoother"


def orientation_method(name: str) -> OrientationMethod:
    return _lookup(ORIENTATION_METHODS, name, "orientation method")


# -- the streaming track estimator (process, record, the session) --------------------------


@dataclass(frozen=True)
class ThesisVariant:
    name: str
    #: Starts from the start-up calibration of the first seconds (gyro bias and orientation
    #: averaged at rest); False: the filter's own start-up (the MATLAB's 1000 packets).
    startup_calibration: bool
    doc: str = ""

    @property
    def label(self) -> str:
        """Its name in a Tracks `method` dict and in qc.json ("thesis-fixed")."""
        return f"thesis-{self.name}"


THESIS_VARIANT_ENTRIES: dict[str, ThesisVariant] = {
    v.name: v
    for v in (
        ThesisVariant("fixed", True, "the thesis filter with its faults corrected"),
        ThesisVariant("published", False, "process_data.m as printed"),
    )
}
THESIS_VARIANTS = tuple(THESIS_VARIANT_ENTRIES)
DEFAULT_THESIS_VARIANT = "fixed"


def thesis_variant(name: str) -> ThesisVariant:
    return _lookup(THESIS_VARIANT_ENTRIES, name, "thesis-filter variant", "choose one of")


#: The `method["position"]` label of a stream estimated without the per-sample position: the
#: thesis filter does not run, velocity and position are NaN (an orientation source with a filter
#: of its own gives orientation, gyro bias and rest).
NO_POSITION = "none"


def thesis_variant_of_label(label: str) -> ThesisVariant | None:
    """The variant a `method` label names ("thesis-fixed" → fixed); None for `NO_POSITION`."""
    if label == NO_POSITION:
        return None
    for v in THESIS_VARIANT_ENTRIES.values():
        if v.label == label:
            return v
    raise KinetrackError(f"unknown position method {label!r}")


def _kinetrack_stream_filter():
    from .. import _core

    return _core.KinetrackFilter()


@dataclass(frozen=True)
class StreamOrientation:
    """Where the streaming estimator's orientation, gyro bias and rest come from; the thesis
    filter always runs for the per-sample position."""

    name: str
    #: A core filter (with run / get_state / set_state) beside the thesis filter; None: the
    #: thesis filter's own outputs.
    make_filter: Callable[[], Any] | None
    doc: str = ""

    def label(self, variant: ThesisVariant | None) -> str:
        """Its name in a Tracks `method` dict: the thesis filter's label, or its own name."""
        return variant.label if self.make_filter is None else self.name


STREAM_ORIENTATION_ENTRIES: dict[str, StreamOrientation] = {
    o.name: o
    for o in (
        StreamOrientation("thesis", None, "the thesis filter itself"),
        StreamOrientation("kinetrack", _kinetrack_stream_filter, "kinetrack's causal filter"),
    )
}
STREAM_ORIENTATIONS = tuple(STREAM_ORIENTATION_ENTRIES)
DEFAULT_STREAM_ORIENTATION = "thesis"


def stream_orientation(name: str) -> StreamOrientation:
    return _lookup(STREAM_ORIENTATION_ENTRIES, name, "orientation filter", "choose one of")


def stream_orientation_of_label(label: str, variant: ThesisVariant | None) -> StreamOrientation:
    """The entry whose `method` label (with this thesis variant; None: no thesis filter runs) is
    `label`."""
    for o in STREAM_ORIENTATION_ENTRIES.values():
        if (o.make_filter is not None or variant is not None) and o.label(variant) == label:
            return o
    raise KinetrackError(f"unknown orientation method {label!r}")


# -- position ------------------------------------------------------------------------------


@dataclass(frozen=True)
class PositionMethod:
    name: str
    #: How it integrates: "stride" (stride-wise ZUPT), "eskf" (strapdown ESKF with zero-velocity
    #: updates), "step-heading" (dead reckoning from initial contacts), "double-integration".
    family: str
    #: Needs a foot-mounted sensor with a foot's ranges (≥ ±8 g, ≥ ±1000 °/s) and no clipping.
    needs_foot_ranges: bool
    #: (eskf) RTS-smoothed after the forward pass.
    smooth: bool = False
    doc: str = ""


POSITION_METHODS: dict[str, PositionMethod] = {
    m.name: m
    for m in (
        PositionMethod("zupt-stride", "stride", True, doc="stride-wise zero-velocity integration (latency one stride)"),
        PositionMethod("zupt", "eskf", True, smooth=True, doc="strapdown ESKF with ZUPT/ZARU, RTS-smoothed"),
        PositionMethod("zupt-causal", "eskf", True, doc="the forward ESKF only"),
        PositionMethod("step-heading", "step-heading", False, doc="step-and-heading from initial contacts"),
        PositionMethod("double-integration", "double-integration", False, doc="the thesis baseline; diverges"),
    )
}
#: Where no drift-compensated method applies.
BASELINE_POSITION = "double-integration"


def position_method(name: str) -> PositionMethod:
    return _lookup(POSITION_METHODS, name, "position method")


# -- placements ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Placement:
    name: str
    #: The drift-compensated position method for this placement; None: only the baseline.
    position: str | None
    doc: str = ""
    #: Worn on a wrist (sleep scoring reads the arm's angle rather than the trunk's posture).
    wrist: bool = False


PLACEMENTS: dict[str, Placement] = {
    p.name: p
    for p in (
        Placement("lower_back", "step-heading", "belt or clip at L3-L5 (the analyses' reference placement)"),
        Placement("trunk", "step-heading", "sternum or upper back"),
        Placement("belt", "step-heading", "waist belt"),
        Placement("foot", "zupt-stride", "instep or heel"),
        Placement("thigh", None),
        Placement("shank", None),
        Placement("wrist", None, wrist=True),
        Placement("left_wrist", None, wrist=True),
        Placement("right_wrist", None, wrist=True),
        Placement("chest", None),
        Placement("head", None),
        Placement("other", None),
    )
}


def placement(name: str | None) -> Placement | None:
    """The placement entry (None for an unknown placement: None); a name not in the registry is
    an error naming the known ones."""
    if name is None:
        return None
    try:
        return PLACEMENTS[name.lower()]
    except KeyError:
        raise KinetrackError(f"unknown placement {name!r}; known: {', '.join(PLACEMENTS)}") from None


def position_method_for(placement_name: str | None) -> str:
    """The default position method of a placement (the baseline where none applies)."""
    p = PLACEMENTS.get((placement_name or "").lower())
    return p.position if p is not None and p.position is not None else BASELINE_POSITION


def is_wrist(placement_name: str | None) -> bool:
    """Worn on a wrist (an unknown or missing placement: no)."""
    p = PLACEMENTS.get((placement_name or "").lower())
    return p is not None and p.wrist


def has_drift_compensation(placement_name: str | None) -> bool:
    p = PLACEMENTS.get((placement_name or "").lower())
    return p is not None and p.position is not None
