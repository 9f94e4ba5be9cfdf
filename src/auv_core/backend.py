"""One formula, two evaluators: numpy (the plant, tests) and CasADi SX (the OCPs).

Every model function in the core takes an ``ops`` argument so the same lines of maths build a
numeric value or a symbolic expression. Vectors are indexed along their first axis, so numpy
callers may pass a (n,) vector or an (n, K) batch of K column vectors.

Static types: a function generic over ``ops`` takes and returns ``typing.Any`` for its values, which
stand for "a float, a numpy array or a ``casadi.SX``" (the type checker cannot follow one formula into
both backends). Plain ``Any``, not an alias such as ``Num = Any``: mypy resolves CasADi's overloaded
functions (``ca.vertcat`` ...) to their first overload, ``Sparsity``, for an argument typed by an alias
of Any, whereas a plain Any gives Any.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Ops:
    """The handful of primitives the model needs, bound to one backend."""

    name: str
    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    abs: Callable[[Any], Any]
    sqrt: Callable[[Any], Any]
    exp: Callable[[Any], Any]
    fmax: Callable[[Any, Any], Any]
    stack: Callable[[list[Any]], Any]  # list of scalars (or rows) -> column vector (or matrix)


def _numpy_stack(items: list[Any]) -> Any:
    """Stack scalars (or equal-shaped rows) along a new first axis, broadcasting mixed shapes.

    ``np.array`` first: for same-shaped items (the plant's scalars, every step of every RK4 stage) it
    is the same copy as ``np.stack`` at a fraction of the cost (no broadcast views); only mixed
    shapes (a scalar beside (K,) batches) need the broadcast."""
    try:
        stacked = np.array(items)
    except ValueError:  # ragged: a scalar beside batches
        return np.stack(np.broadcast_arrays(*items))
    return stacked


NUMPY = Ops(name="numpy", sin=np.sin, cos=np.cos, abs=np.abs, sqrt=np.sqrt, exp=np.exp, fmax=np.maximum,
            stack=_numpy_stack)

CASADI = Ops(name="casadi", sin=ca.sin, cos=ca.cos, abs=ca.fabs, sqrt=ca.sqrt, exp=ca.exp, fmax=ca.fmax,
             stack=lambda items: ca.vertcat(*items))


def ops_for(value: object) -> Ops:
    """The backend matching ``value``: CasADi for symbolic or DM input, numpy otherwise."""
    if isinstance(value, (ca.SX, ca.MX, ca.DM)):
        return CASADI
    return NUMPY
