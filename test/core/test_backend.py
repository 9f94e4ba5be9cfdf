"""The numpy backend's stack: the plant's hot path (docs/PERFORMANCE.md) must give exactly what a
broadcast np.stack gives, for the plant's scalars and for batches alike."""

import numpy as np
import pytest

from auv_core.backend import NUMPY


def _reference(items):
    return np.stack(np.broadcast_arrays(*items))


@pytest.mark.parametrize("items", [
    [np.float64(1.5), 2.0, np.float64(-3.25), 0.0],          # the plant: numpy and Python scalars
    [np.arange(4.0), np.ones(4), np.full(4, 7.0)],            # equal batches
    [np.arange(3.0), 0.0, np.arange(3.0) * 2.0],              # a scalar beside batches: broadcast
    [np.arange(6.0).reshape(2, 3), 1.0],                      # rows beside a scalar
    [1, 2, 3],                                                # integers keep their dtype
])
def test_stack_is_exactly_a_broadcast_stack(items):
    got, want = NUMPY.stack(items), _reference(items)
    assert got.shape == want.shape and got.dtype == want.dtype
    assert np.array_equal(got, want)


def test_ragged_items_that_do_not_broadcast_are_refused():
    with pytest.raises(ValueError):
        NUMPY.stack([np.arange(3.0), np.arange(4.0)])
