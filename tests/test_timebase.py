"""Clock time: local days cut at midnight in the patient's zone (23-h and 25-h days at the
daylight-saving changes), explicit conversion of datetime input, naive times refused without a
zone. Truth: the IANA rules for Europe/Berlin and America/New_York (2026: CET→CEST on 29 March,
CEST→CET on 25 October; EST→EDT on 8 March, EDT→EST on 1 November)."""

from __future__ import annotations

from datetime import date, datetime, timedelta, timezone
from zoneinfo import ZoneInfo

import numpy as np
import pandas as pd
import pytest

from kinetrack import timebase
from kinetrack.timebase import Clock, ZoneError, as_time_s

UTC = timezone.utc


@pytest.mark.parametrize(
    "tz, start, short_or_long, hours",
    [
        ("Europe/Berlin", datetime(2026, 3, 27, 9, 0, tzinfo=UTC), date(2026, 3, 29), 23),
        ("Europe/Berlin", datetime(2026, 10, 23, 9, 0, tzinfo=UTC), date(2026, 10, 25), 25),
        ("America/New_York", datetime(2026, 3, 6, 18, 0, tzinfo=UTC), date(2026, 3, 8), 23),
        ("America/New_York", datetime(2026, 10, 30, 18, 0, tzinfo=UTC), date(2026, 11, 1), 25),
    ],
)
def test_days_are_cut_at_local_midnight_across_dst(tz, start, short_or_long, hours):
    clock = Clock(start_utc=start, tz=tz)
    days = clock.days(0.0, 5 * 86400.0)
    lengths = {d: (b - a) / 3600 for d, a, b in days}
    assert lengths[short_or_long] == hours
    assert all(h == 24 for d, h in lengths.items() if d != short_or_long)
    for d, a, b in days:  # each boundary is 00:00 local on its date
        loc = clock.local(a)
        assert (loc.date(), loc.hour, loc.minute) == (d, 0, 0)
        assert clock.local(b).date() == d + timedelta(days=1)
    # The first day contains device time 0.
    assert days[0][1] <= 0 < days[0][2]


def test_midnights_agree_with_the_report_clock():
    from kinetrack.present.report.localtime import Clock as ReportClock

    start = datetime(2026, 3, 27, 21, 30, tzinfo=UTC)
    a = Clock(start, "Europe/Berlin").midnights(0, 6 * 86400)
    b = ReportClock(start, "Europe/Berlin").midnights(0, 6 * 86400)
    assert np.array_equal(a, b)


def test_labels_show_local_clock_with_its_offset():
    clock = Clock(datetime(2026, 3, 29, 0, 30, tzinfo=UTC), "Europe/Berlin")
    labels = clock.labels(np.array([0.0, 3600.0]))
    assert labels == ["2026-03-29 01:30:00+0100", "2026-03-29 03:30:00+0200"]
    assert clock.hhmm(3600.0) == "03:30"
    assert clock.iso(0.0) == "2026-03-29T01:30:00+01:00"
    assert clock.device_s(datetime(2026, 3, 29, 3, 30)) == 3600.0


def test_aware_pandas_times_are_converted_at_their_instants():
    idx = pd.date_range("2026-10-25 01:30", periods=4, freq="30min", tz="Europe/Berlin", ambiguous=True)
    t_s, start = as_time_s(idx)
    assert start == datetime(2026, 10, 24, 23, 30, tzinfo=UTC)
    assert np.allclose(t_s, [0, 1800, 3600, 5400])
    s = pd.Series(idx)
    assert np.array_equal(as_time_s(s)[0], t_s)
    t2, s2 = as_time_s([datetime(2026, 1, 1, 0, 0, tzinfo=UTC), datetime(2026, 1, 1, 0, 0, 1, tzinfo=UTC)])
    assert list(t2) == [0.0, 1.0] and s2 == datetime(2026, 1, 1, tzinfo=UTC)


def test_naive_times_are_refused_unless_a_zone_is_given():
    naive = pd.date_range("2026-07-01 12:00", periods=3, freq="1s")
    with pytest.raises(ZoneError, match="naive"):
        as_time_s(naive)
    with pytest.raises(ZoneError, match="datetime64"):
        as_time_s(naive.to_numpy())
    with pytest.raises(ZoneError, match="naive"):
        as_time_s(pd.Series(naive))
    t_s, start = as_time_s(naive.to_numpy(), tz="Europe/Berlin")
    assert start == datetime(2026, 7, 1, 10, 0, tzinfo=UTC)  # CEST = UTC+2
    assert list(t_s) == [0.0, 1.0, 2.0]
    with pytest.raises(ZoneError, match="unknown time zone"):
        as_time_s(naive, tz="Mars/Olympus")
    # Numbers stay seconds, with no instant.
    t_s, start = as_time_s(np.array([0, 1, 2]))
    assert t_s.dtype == np.float64 and start is None


def test_offsets_and_fixed_zones():
    assert timebase.parse_offset("GMT -04:00") == -4 * 3600
    assert timebase.parse_offset("-05:00:00") == -5 * 3600
    assert timebase.parse_offset("+0530") == 5.5 * 3600
    assert timebase.parse_offset("") is None
    z = timebase.fixed_offset_zone(-5 * 3600)
    assert z == "Etc/GMT+5"
    assert datetime(2026, 7, 1, tzinfo=ZoneInfo(z)).utcoffset() == timedelta(hours=-5)
    assert timebase.fixed_offset_zone(5.5 * 3600) is None
    assert timebase.fixed_offset_zone(0) == "UTC"
    with pytest.raises(ZoneError):
        Clock(datetime(2026, 1, 1), "UTC")  # naive start


def test_unknown_start_uses_the_recording_clock():
    c = Clock(None, "UTC", day_offset_s=3600.0)
    assert not c.known
    m = c.midnights(0, 2 * 86400)
    assert m[0] == -3600.0 and np.allclose(np.diff(m), 86400)
