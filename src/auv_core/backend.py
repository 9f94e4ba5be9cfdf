"""One formula, two evaluators: numpy (the plant, tests) and CasADi SX (the OCPs).

Every model function in the core takes an ``ops`` argument so the same lines of maths build a
numeric value or a symbolic expression. Vectors are indexed along their first axis, so numpy
callers may pass a (n,) vector or an (n, K) batch of K column vectors.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Ops:
    """The handful of primitives the model needs, bound to one backend."""

    name: str
    sin: Callable
    cos: Callable
    abs: Callable
    sqrt: Callable
    exp: Callable
    fmax: Callable
    stack: Callable  # list of scalars (or rows) -> column vector (or matrix)


NUMPY = Ops(
    name="numpy",
    sin=np.sin,
    cos=np.cos,
    abs=np.abs,
    sqrt=np.sqrt,
    exp=np.exp,
    fmax=np.maximum,
    stack=lambda items: np.stack(np.broadcast_arrays(*items)),
)

CASADI = Ops(
    name="casadi",
    sin=ca.sin,
    cos=ca.cos,
    abs=ca.fabs,
    sqrt=ca.sqrt,
    exp=ca.exp,
    fmax=ca.fmax,
    stack=lambda items: ca.vertcat(*items),
)


def ops_for(value) -> Ops:
    """The backend matching ``value``: CasADi for symbolic or DM input, numpy otherwise."""
    if isinstance(value, (ca.SX, ca.MX, ca.DM)):
        return CASADI
    return NUMPY
