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
from collections.abc import Callable, Sequence

import numpy as np

from pipeline.bslip.constants import POLICY_CODES
from pipeline.bslip.poincare import map_raw
from pipeline.bslip.variational import exact_jacobian
from pipeline.maps.periodic import search_points

#: The kernel groups :func:`warm_up` compiles, in order, with what needs them. "map" holds
#: the integrator that the other two call: compiled first, it is loaded from the cache (not
#: compiled again) by whichever process compiles "search" or "continuation" after it, so
#: that those two can compile at once in two processes (``groundrun run``'s solver process
#: and its main process).
KERNELS = (
    ("map", "the Poincaré map and its integrator, which every solver kernel calls (poincare_map_nb)"),
    ("search", "fixed-point searches of the maps and the overlay (search_chunk_nb)"),
    ("continuation", "exact DP for the continuation of the overlay's margins of safety (section_jacobian_nb)"),
)  # fmt: skip

_Y_STAR = 4.020911871702355  # the symmetric fixed point at k̂ 5.3, φ0 65°, Ê 10


def _map() -> None:
    angle = math.radians(65.0)
    code = POLICY_CODES["aperture"]
    map_raw(0.0, _Y_STAR, energy_hat=10.0, k_hat=5.3, policy_code=code, angle=angle)


def _search() -> None:
    search_points(np.array([[5.3, math.radians(65.0), 10.0]]), policy="aperture")


def _continuation() -> None:
    angle = math.radians(65.0)
    code = POLICY_CODES["aperture"]
    exact_jacobian(0.0, _Y_STAR, k_hat=5.3, energy_hat=10.0, policy_code=code, angle=angle)


_STEPS = {"map": _map, "search": _search, "continuation": _continuation}


def warm_up(
    report: Callable[[str], None] | None = None, *, groups: Sequence[str] | None = None
) -> dict[str, float]:
    """Compile or load the kernels of :data:`KERNELS` (or of ``groups``); seconds per group.

    Parameters
    ----------
    report : callable, optional
        Called with one line before and after each group (e.g. ``print``).
    groups : sequence of str, optional
        The groups to get ready, in this order (default: all of :data:`KERNELS`).

    Returns
    -------
    dict of str to float
        Wall seconds per kernel group (a fraction of a second each when the cache is warm).
    """
    described = dict(KERNELS)
    chosen = list(described) if groups is None else list(groups)
    unknown = [name for name in chosen if name not in described]
    if unknown:
        raise ValueError(f"unknown kernel groups {unknown}; known: {list(described)}")
    seconds = {}
    for name in chosen:
        if report is not None:
            report(f"{name}: {described[name]} ...")
        began = time.perf_counter()
        _STEPS[name]()
        seconds[name] = time.perf_counter() - began
        if report is not None:
            report(f"{name}: ready in {seconds[name]:.1f} s")
    return seconds
