"""The sonar's LaserScan: round trip, REP-117 values kept, bad scans refused naming the field."""

import math

import numpy as np
import pytest

from auv_core.obstacles import ObstacleState
from auv_core.sonar import Sonar, SonarParams
from auv_msgs_py import conversions as cv


def _scan():
    sonar = Sonar(SonarParams(enabled=True, dropout_probability=0.2, seed=2))
    return sonar.scan(1.4, np.array([0.0, 0.0, 0.3]), [ObstacleState(1, (2.0, 0.0), 0.4),
                                                         ObstacleState(2, (0.05, 0.05), 0.01)])


def test_a_scan_round_trips_in_the_body_frame_with_inf_and_nan_kept():
    scan = _scan()
    msg = cv.scan_to_laserscan(scan, "auv1/base_link")
    assert msg.header.frame_id == "auv1/base_link" and cv.time_to_sec(msg.header.stamp) == pytest.approx(1.4)
    back = cv.scan_from_laserscan(msg, "auv1/base_link")
    finite = np.isfinite(scan.ranges)
    np.testing.assert_allclose(back.ranges[finite], scan.ranges[finite], rtol=1e-6)
    assert np.array_equal(np.isnan(back.ranges), np.isnan(scan.ranges))
    assert np.array_equal(np.isposinf(back.ranges), np.isposinf(scan.ranges))
    assert back.angle_increment == pytest.approx(scan.angle_increment)


@pytest.mark.parametrize(("field", "change"), [
    ("frame_id", lambda m: setattr(m.header, "frame_id", "map")),
    ("angle_increment", lambda m: setattr(m, "angle_increment", 0.0)),
    ("angle_min", lambda m: setattr(m, "angle_min", math.nan)),
    ("angle_max", lambda m: setattr(m, "angle_max", m.angle_max + 1.0)),
    ("ranges", lambda m: setattr(m, "ranges", [1.0])),
    ("range_max", lambda m: setattr(m, "range_min", 7.0)),
    ("angle_increment", lambda m: (setattr(m, "angle_increment", 0.1),
                                   setattr(m, "angle_max", m.angle_min + 0.1 * 359))),
])
def test_a_bad_scan_is_refused_naming_the_field(field, change):
    msg = cv.scan_to_laserscan(_scan())
    change(msg)
    with pytest.raises(cv.MessageRejected, match=field):
        cv.scan_from_laserscan(msg)
