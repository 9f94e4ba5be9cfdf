"""A status file rewritten at a bounded rate (``processes.StatusFile``, the simulator's ``outcome_file``):
a reader always finds one whole offered record, never one older than the interval allows, and the
records a reader must not miss are written at once."""

from __future__ import annotations

import pytest

from auv_msgs_py.processes import StatusFile, read_json


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_the_file_lags_the_newest_record_by_at_most_the_interval(tmp_path):
    path, clock = tmp_path / "state.json", FakeClock()
    status = StatusFile(path, 0.02, clock)
    status.offer({"step": 0})
    assert read_json(path) == {"step": 0}  # the first one at once
    for step in range(1, 5):  # 4 steps within 5 ms: kept
        clock.now += 0.001
        status.offer({"step": step})
        assert read_json(path) == {"step": 0}
    status.flush_due()
    assert read_json(path) == {"step": 0}  # not yet due
    clock.now = 0.02
    status.flush_due()  # the lock-step watch while the next step is awaited
    assert read_json(path) == {"step": 4} and status.writes == 2
    clock.now += 0.001
    status.offer({"step": 5, "collided": True}, force=True)  # a reader must not miss it
    assert read_json(path) == {"step": 5, "collided": True}
    clock.now += 0.001
    status.offer({"step": 6})
    status.flush()  # shutdown: whatever the interval
    assert read_json(path) == {"step": 6}
    status.flush()  # nothing kept: nothing written
    assert status.writes == 4
    assert not (tmp_path / "state.json.tmp").exists()


def test_interval_zero_writes_every_record(tmp_path):
    path = tmp_path / "state.json"
    status = StatusFile(path, 0.0, FakeClock())
    for step in range(3):
        status.offer({"step": step})
        assert read_json(path) == {"step": step}
    assert status.writes == 3


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), "0.02"])
def test_a_bad_interval_is_refused_naming_it(tmp_path, bad):
    with pytest.raises(ValueError, match="min_interval_s") as err:
        StatusFile(tmp_path / "s.json", bad)
    assert repr(bad) in str(err.value)
