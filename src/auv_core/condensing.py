"""Single shooting condensed stage by stage: a horizon's state residuals and their exact Jacobians
from one stage function, called once per stage (the tracker's OCP, SPEC §8, §12).

The tracker predicts x_{i+1} = RK4(x_i, f_i) over the horizon and penalises r_{i+1} = w ⊙ e(x_{i+1},
x_D,i+1) (``w`` = √diag Q, ``e`` the error with its heading wrapped: ∂r/∂x = diag w). Differentiating the
whole roll-out as one SX graph gives straight-line code that grows with N²: 42 k instructions, a 0.5 MB
object at N = 10, which other code evicts from the caches between two control steps. Here the chain rule
runs stage by stage instead, for every block v of variables the residuals are differentiated in:

    S_0[v] = ∂x_0/∂v,    S_{i+1}[v] = A_i S_i[v] + B_i D_i[v],    ∂r_{i+1}/∂v = diag(w) S_{i+1}[v],

with A_i = ∂x_{i+1}/∂x_i and B_i = ∂x_{i+1}/∂f_i from one compiled stage function and D_i[v] = ∂f_i/∂v
(diagonal: the thrust model never couples axes). A block whose S and D are still zero is skipped, so
the decision blocks cost the triangle of the horizon, not its square. The result is an MX graph of one
stage function and one block product per block size, called N times: about 0.1 MB of code for the same
numbers to rounding (``test_condensing.py`` compares them with CasADi's own derivative of the roll-out).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

#: States of the model (x, y, ψ, u, v, r) and entries of a stage's force (X, Y, N).
NX, NF = 6, 3


@dataclass(frozen=True)
class Block:
    """A block of variables the residuals are differentiated in.

    ``initial``: ∂x_0/∂v (6, size), or None (x_0 does not depend on it); ``gains``: per stage i the
    diagonal of ∂f_i/∂v (3,) [force per unit of v], or None where f_i does not depend on it. A block
    of size k with gains has k = 3."""

    size: int
    initial: np.ndarray | None
    gains: Sequence[np.ndarray | None]

    def __post_init__(self) -> None:
        if any(gain is not None for gain in self.gains) and self.size != NF:
            raise ValueError(f"Block.size: a block a stage's force depends on has {NF} entries, "
                             f"got {self.size}")


@dataclass(frozen=True)
class Stage:
    """One stage of the roll-out, ``function``: (x_i, f_i, x_D,i+1) → (x_{i+1}, r_{i+1}, A_i, B_i) in SX,
    and the weights w (6,) its residual r = w ⊙ e carries (:func:`stage_function`)."""

    function: ca.Function
    weights: np.ndarray


def stage_function(rhs: Callable[[Any, Any], Any], step: Callable[..., Any], sample_time: float,
                   weights: np.ndarray, error: Callable[[Any, Any], Any]) -> Stage:
    """One stage of the roll-out.

    ``step(rhs, x, f, T)`` integrates ẋ = rhs(x, f) over ``sample_time`` T [s] (RK4 of the model),
    ``error(x, x_D)`` is the state error whose derivative in x is the identity, ``weights`` w (6,)."""
    x, f, ref = ca.SX.sym("x", NX), ca.SX.sym("f", NF), ca.SX.sym("x_ref", NX)
    nxt = step(rhs, x, f, sample_time)
    residual = ca.DM(weights) * error(nxt, ref)
    function = ca.Function("condensed_stage", [x, f, ref],
                           [nxt, residual, ca.jacobian(nxt, x), ca.jacobian(nxt, f)])
    return Stage(function, np.asarray(weights, dtype=float))


def _propagation(size: int, forced: bool, weights: np.ndarray) -> ca.Function:
    """S ↦ (A S + B diag(d), diag(w)(A S + B diag(d))) for one block of ``size`` columns (SX)."""
    a, s = ca.SX.sym("A", NX, NX), ca.SX.sym("S", NX, size)
    nxt = a @ s
    inputs = [a, s]
    if forced:
        b, d = ca.SX.sym("B", NX, NF), ca.SX.sym("d", NF)
        nxt = nxt + b @ ca.diag(d)
        inputs += [b, d]
    return ca.Function(f"condensed_block_{size}{'f' if forced else ''}", inputs,
                       [nxt, ca.diag(ca.DM(weights)) @ nxt])


def condensed_residuals(stage: Stage, x0: ca.MX, forces: Sequence[ca.MX], refs: Sequence[ca.MX],
                        blocks: Sequence[Sequence[Block]]) -> tuple[ca.MX, list[ca.MX]]:
    """The stacked residuals r_1..r_M of the roll-out from x0 under ``forces`` f_0..f_{M−1} (MX, 3 each)
    towards ``refs`` x_D,1..x_D,M, and per group of ``blocks`` the Jacobian (6M, Σ sizes) of the
    residuals in that group's blocks, side by side in their order. The Jacobians keep their structural
    zeros: densify once, where the caller assembles its whole matrix (each densify is a copy)."""
    steps = len(forces)
    if len(refs) != steps:
        raise ValueError(f"condensed_residuals: {steps} forces but {len(refs)} references")
    functions: dict[tuple[int, bool], ca.Function] = {}

    def propagate(block: Block, sens: ca.MX | None, a: ca.MX, b: ca.MX, gain: np.ndarray | None
                  ) -> tuple[ca.MX | None, ca.MX | None]:
        """S_{i+1} and diag(w) S_{i+1} of one block; (None, None) while both S and D are zero."""
        if sens is None and gain is None:
            return None, None
        key = (block.size, gain is not None)
        if key not in functions:
            functions[key] = _propagation(block.size, gain is not None, stage.weights)
        args = [a, ca.MX(NX, block.size) if sens is None else sens]
        if gain is not None:
            args += [b, ca.MX(ca.DM(gain))]
        nxt, weighted = functions[key](*args)
        return nxt, weighted

    flat = [block for group in blocks for block in group]
    sens: list[ca.MX | None] = [None if block.initial is None else ca.MX(ca.DM(block.initial))
                                for block in flat]
    residuals, rows = [], []
    x = x0
    for i in range(steps):
        x, residual, a, b = stage.function(x, forces[i], refs[i])
        residuals.append(residual)
        row = []
        for k, block in enumerate(flat):
            sens[k], weighted = propagate(block, sens[k], a, b, block.gains[i])
            row.append(ca.MX(NX, block.size) if weighted is None else weighted)
        rows.append(row)
    jacobians, start = [], 0
    for group in blocks:
        columns = slice(start, start + len(group))
        jacobians.append(ca.vertcat(*[ca.horzcat(*row[columns]) for row in rows]))
        start += len(group)
    return ca.vertcat(*residuals), jacobians


__all__ = ["Block", "Stage", "condensed_residuals", "stage_function"]
