"""param_docs keeps each dataclass's descriptions and ranges on disk so a node does not work them out
again at every start (~0.1-0.25 s CPU per node): what it reads back must be what it would work out, and
an edited source must never be answered from an entry written for the old one. ROS-free."""

from __future__ import annotations

import importlib
import json
import sys

import pytest

from auv_msgs_py import param_docs

SOURCE = '''
from dataclasses import dataclass


@dataclass(frozen=True)
class Gains:
    """Controller gains; ``kp`` the proportional gain [1/s]."""

    kp: float = 1.0
    steps: int = 10  # iterations per step

    def __post_init__(self):
        if not 0.0 <= self.kp <= LIMIT:
            raise ValueError(f"kp must be in [0, {LIMIT}], got {self.kp}")
        if self.steps < 1:
            raise ValueError(f"steps must be >= 1, got {self.steps}")


LIMIT = 5.0
'''


@pytest.fixture
def gains_module(tmp_path, monkeypatch):
    """A fresh module ``cached_gains`` from SOURCE (``load(text)`` rewrites and reloads it); the cache
    in ``tmp_path/cache``."""
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(param_docs, "cache_directory", lambda: tmp_path / "cache")

    def load(text: str):
        (tmp_path / "cached_gains.py").write_text(text)
        sys.modules.pop("cached_gains", None)
        importlib.invalidate_caches()
        param_docs._described.cache_clear()
        param_docs._package_digest.cache_clear()
        return importlib.import_module("cached_gains")

    yield load, tmp_path / "cache"
    sys.modules.pop("cached_gains", None)
    param_docs._described.cache_clear()
    param_docs._package_digest.cache_clear()


def test_the_entry_read_back_is_what_is_worked_out(gains_module):
    load, cache = gains_module
    cls = load(SOURCE).Gains
    worked_out = (param_docs._field_docs(cls), param_docs._field_bounds(cls))
    assert worked_out[1] == {"kp": (0.0, 5.0), "steps": (1, None)}
    assert (param_docs.field_docs(cls), param_docs.field_bounds(cls)) == worked_out
    (entry,) = cache.glob("cached_gains.Gains-*.json")
    param_docs._described.cache_clear()  # a new process: from the file
    assert (param_docs.field_docs(cls), param_docs.field_bounds(cls)) == worked_out
    assert isinstance(param_docs.field_bounds(cls)["steps"][0], int)
    entry.write_text("{not json")  # a damaged entry is worked out again, not an error
    param_docs._described.cache_clear()
    assert param_docs.field_bounds(cls) == worked_out[1]
    assert json.loads(entry.read_text())["bounds"]["kp"] == [0.0, 5.0]


def test_an_edited_source_gets_a_new_entry_and_the_old_one_goes(gains_module):
    load, cache = gains_module
    assert param_docs.field_bounds(load(SOURCE).Gains)["kp"] == (0.0, 5.0)
    (old,) = cache.glob("cached_gains.Gains-*.json")
    # The bound is changed away from the class (a module constant): the source hash still sees it.
    edited = load(SOURCE.replace("LIMIT = 5.0", "LIMIT = 8.0"))
    assert param_docs.field_bounds(edited.Gains)["kp"] == (0.0, 8.0)
    (new,) = cache.glob("cached_gains.Gains-*.json")
    assert new != old


def test_a_class_made_inside_a_function_is_not_kept(gains_module):
    _, cache = gains_module
    from dataclasses import dataclass

    @dataclass
    class Local:
        x: float = 1.0  # a value [m]

    assert param_docs.field_docs(Local) == {"x": "Local.x (float): a value [m]"}
    assert not cache.exists()
