"""Compile (or load from numba's cache) the solver kernels that ``groundrun run`` and ``map`` use.

The compiled solver is numba code, compiled on first use and cached on disk
(``NUMBA_CACHE_DIR``, else ``__pycache__`` beside the package, else the user's cache
folder when the package folder is read-only). A fresh installation has an empty cache,
so the first command that solves the model compiles first (about 21 s of CPU time for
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
from pipeline.bslip.paper_search import paper_search_linearised
from pipeline.bslip.poincare import map_raw
from pipeline.bslip.search_common import ENERGY_MODE_ENERGY, admissible_interval, linearise
from pipeline.bslip.symmetric_search import exhaustive_roots, verify_root
from pipeline.bslip.variational import exact_jacobian
from pipeline.maps import search as S
from pipeline.maps.periodic import option_vectors, search_points

#: The kernel groups :func:`warm_up` compiles, in order, with what needs them. "map" holds
#: the integrator that every other group calls: compiled first, it is loaded from the cache
#: (not compiled again) by whichever process compiles a later group. "roots" and "paper" are
#: the two halves of the search loop ("search"), which loads them from the cache when they
#: are there; so that, after "map", ``groundrun run``'s solver process can compile "roots"
#: while its main process compiles "paper" and then "continuation", each on its own core.
KERNELS = (
    ("map", "the Poincaré map and its integrator, which every solver kernel calls (poincare_map_nb)"),
    ("roots", "the exhaustive search for symmetric fixed points and their verification (exhaustive_roots)"),
    ("paper", "the paper's ten-start Newton search and the linearisation DP (paper_search_linearised)"),
    ("search", "the fixed-point search loop of the maps and the overlay, over the two above (search_chunk_nb)"),
    ("continuation", "exact DP for the continuation of the overlay's margins of safety (section_jacobian_nb)"),
)  # fmt: skip

_Y_STAR = 4.020911871702355  # the symmetric fixed point at k̂ 5.3, φ0 65°, Ê 10


def _map() -> None:
    angle = math.radians(65.0)
    code = POLICY_CODES["aperture"]
    map_raw(0.0, _Y_STAR, energy_hat=10.0, k_hat=5.3, policy_code=code, angle=angle)


def _search() -> None:
    search_points(np.array([[5.3, math.radians(65.0), 10.0]]), policy="aperture")


def _search_part_arguments():
    # the argument types with which search_chunk_nb calls its parts: from Python, the same
    # types give the same compiled specialisation, which search_chunk_nb then loads
    iopt, fopt = option_vectors({}, policy="aperture")
    n_events = int(iopt[S.IO_MAXEV])
    event_log = (
        np.zeros(n_events, dtype=np.int64),
        np.zeros(n_events),
        np.zeros((n_events, 4)),
        np.zeros((n_events, 2)),
    )
    return 5.3, math.radians(65.0), 10.0, POLICY_CODES["aperture"], iopt, fopt, event_log


def _roots() -> None:
    k_hat, angle, energy, code, iopt, fopt, event_log = _search_part_arguments()
    _, low, high = admissible_interval(k_hat, angle, energy, code, ENERGY_MODE_ENERGY)
    roots = np.full(4, math.nan)
    exhaustive_roots(k_hat, angle, energy, code, iopt, fopt, low, high, roots, *event_log)
    verified = np.empty(S.N_FLOAT)
    verify_root(_Y_STAR, k_hat, angle, energy, code, iopt, fopt, *event_log, verified)


def _paper() -> None:
    k_hat, angle, energy, code, iopt, fopt, event_log = _search_part_arguments()
    solutions = np.full((8, 2), math.nan)
    first_dp = np.empty(7)
    paper_search_linearised(k_hat, angle, energy, code, iopt, fopt, solutions, first_dp, *event_log)
    linearise(0.0, _Y_STAR, energy, code, angle, k_hat, iopt, fopt, *event_log)


def _continuation() -> None:
    angle = math.radians(65.0)
    code = POLICY_CODES["aperture"]
    exact_jacobian(0.0, _Y_STAR, k_hat=5.3, energy_hat=10.0, policy_code=code, angle=angle)


_STEPS = {
    "map": _map,
    "roots": _roots,
    "paper": _paper,
    "search": _search,
    "continuation": _continuation,
}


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
