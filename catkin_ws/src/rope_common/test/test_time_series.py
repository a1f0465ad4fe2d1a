"""rope_common.time_series: the value nearest a time, within a bound."""

import pytest

from rope_common.time_series import nearest_in_time

pytestmark = pytest.mark.unit


def test_the_nearest_stamp_wins_within_the_bound():
    series = [(1.0, "a"), (2.0, "b"), (4.0, "c")]
    assert nearest_in_time(series, 2.9) == "b"
    assert nearest_in_time(series, 3.1) == "c"
    assert nearest_in_time(series, 3.0) == "b"  # equally near: the first
    assert nearest_in_time(series, 10.0) == "c"
    assert nearest_in_time(series, 10.0, within_s=0.5) is None
    assert nearest_in_time(series, 4.4, within_s=0.5) == "c"
    assert nearest_in_time([], 1.0) is None
