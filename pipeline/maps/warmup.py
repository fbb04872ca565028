"""Compile (or load from numba's cache) the solver kernels that ``groundrun run`` and ``map`` use.

The compiled solver is numba code, compiled on first use and cached on disk
(``NUMBA_CACHE_DIR``, else ``__pycache__`` beside the package, else the user's cache
folder when the package folder is read-only). A fresh installation has an empty cache,
so the first command that solves the model compiles first (about 25 s of CPU time for
every group on a 2-core machine, more wall time when the machine is busy;
``benchmarks/bench_compile.py``). :func:`warm_up` does that once, ahead of time (``groundrun warmup``, run by the
README's installation steps), one kernel at a time, saying which.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from pipeline.bslip.constants import POLICY_CODES
from pipeline.bslip.poincare import map_raw
from pipeline.bslip.variational import exact_jacobian
from pipeline.maps.periodic import search_points

#: The kernel groups :func:`warm_up` compiles, in order, with what needs them.
KERNELS = (
    ("search", "fixed-point searches of the maps and the overlay (search_chunk_nb)"),
    ("continuation", "branch continuation of the overlay's margins of safety (map, exact DP)"),
)


def _search() -> None:
    search_points(np.array([[5.3, math.radians(65.0), 10.0]]), policy="aperture")


def _continuation() -> None:
    y_star = 4.020911871702355  # the symmetric fixed point at k̂ 5.3, φ0 65°, Ê 10
    angle = math.radians(65.0)
    code = POLICY_CODES["aperture"]
    map_raw(0.0, y_star, energy_hat=10.0, k_hat=5.3, policy_code=code, angle=angle)
    exact_jacobian(0.0, y_star, k_hat=5.3, energy_hat=10.0, policy_code=code, angle=angle)


_STEPS = {"search": _search, "continuation": _continuation}


def warm_up(report: Callable[[str], None] | None = None) -> dict[str, float]:
    """Compile or load every kernel of :data:`KERNELS`; seconds per group.

    Parameters
    ----------
    report : callable, optional
        Called with one line before and after each group (e.g. ``print``).

    Returns
    -------
    dict of str to float
        Wall seconds per kernel group (a fraction of a second each when the cache is warm).
    """
    seconds = {}
    for name, what in KERNELS:
        if report is not None:
            report(f"{name}: {what} ...")
        began = time.perf_counter()
        _STEPS[name]()
        seconds[name] = time.perf_counter() - began
        if report is not None:
            report(f"{name}: ready in {seconds[name]:.1f} s")
    return seconds
