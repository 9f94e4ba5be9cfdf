"""CasADi at run time: compiled code cached on disk, and zero-copy calls (SPEC §12).

SPEC §12: build solver objects once, call them many times; compiled code is cached. The tracker's step
data (the residuals of a condensed horizon and their Gauss-Newton Jacobian) takes ≈ 0.4 ms in CasADi's
virtual machine and ≈ 20 µs compiled. The cache key is a hash of the serialised function and the
CasADi version, so a changed problem never loads stale code.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .cache_dir import default_cache_dir


def compiled(function: ca.Function, cache_dir: str | os.PathLike[str] | None = None) -> ca.Function:
    """``function`` as native code loaded from the cache (compiled with the system C compiler on a miss).

    Falls back to the uncompiled function, with a warning, when no compiler is available or it fails,
    so a missing toolchain costs speed, never correctness.
    """
    directory = Path(cache_dir) if cache_dir else default_cache_dir()
    # casadi's stubs omit __version__ (set at import time in casadi/__init__.py).
    version: str = ca.__version__  # type: ignore[attr-defined]
    key = hashlib.sha1((version + function.serialize()).encode()).hexdigest()[:16]
    name = function.name()
    library = directory / f"{name}_{key}.so"
    if not library.exists():
        compiler = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
        if compiler is None:
            warnings.warn(f"no C compiler: {name} runs uncompiled (slower)", stacklevel=2)
            return function
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=directory) as work:
            source = Path(work) / f"{name}.c"
            gen = ca.CodeGenerator(source.name, {"with_header": False})
            gen.add(function)
            gen.generate(work + os.sep)
            partial = Path(work) / library.name
            result = subprocess.run(
                [compiler, "-O1", "-fPIC", "-shared", "-o", str(partial), str(source), "-lm"],
                capture_output=True, text=True, check=False,
            )
            if result.returncode != 0:
                warnings.warn(f"compiling {name} failed, running uncompiled: {result.stderr[:500]}",
                              stacklevel=2)
                return function
            os.replace(partial, library)  # atomic: a parallel process sees the whole file or none
    return ca.external(name, str(library))




class BufferedCall:
    """Call a CasADi Function through preallocated numpy buffers (no DM conversions).

    A plain Python call converts every argument and result to/from DM, which for the tracker's
    30 x 30 QP costs ~10x the solve itself (SPEC §12: the per-step overhead must stay below the solve).
    ``inputs[i]`` / ``outputs[i]`` are flat float arrays of the i-th argument's / result's nonzeros
    (column-major); write the inputs in place, call, read the outputs.
    """

    def __init__(self, function: ca.Function) -> None:
        self.function = function
        self.inputs = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self.outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self._buffer, self._evaluate = function.buffer()
        # Two stub gaps: casadi's stubs declare the byte size as required (the SWIG wrapper takes it
        # from the buffer), and numpy's give ndarray __buffer__ only for Python >= 3.12.
        for i, array in enumerate(self.inputs):
            self._buffer.set_arg(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        for i, array in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(array))  # type: ignore[call-arg, arg-type]

    def __call__(self) -> list[np.ndarray]:
        self._evaluate()
        return self.outputs

    def stats(self) -> dict[str, Any]:
        """Solver statistics of the last call (the buffer's own memory object, not the function's)."""
        return self._buffer.stats()


__all__ = ["BufferedCall", "compiled", "default_cache_dir"]
