"""The dimensionless BSLIP solver for grounded running (Andrada, Rode & Blickhan 2013, secs. 2.2–2.3).

Public API (see ``docs/bslip.md`` for conventions, tolerances and a sketch):

- :func:`fixed_point`, :func:`fixed_point_at_gr` -> :class:`FixedPointResult`;
  :func:`fixed_points` (every fixed point at a parameter point) -> :class:`FixedPointSet`
- :func:`exact_jacobian`: DP from the variational equations (:mod:`pipeline.bslip.variational`)
- :func:`poincare_map` -> :class:`MapResult`; :func:`symmetric_residual` -> :class:`ResidualResult`
- :func:`simulate`, :func:`simulate_fixed_point` -> :class:`Trajectory`; :class:`BirdScale` (SI)
- :class:`SolverOptions`: the ``[solver]`` settings as one object (``options=`` of :func:`fixed_point`)
- :mod:`pipeline.bslip.fast`: the numba kernels (nopython-callable), :mod:`pipeline.bslip.reference`:
  the scipy path.

Importing this package does not compile anything; the kernels load (from numba's
cache) on first use.
"""

from pipeline.bslip.constants import GRAVITY_M_S2
from pipeline.bslip.fixed_point import (
    FixedPointResult,
    FixedPointSet,
    classify_stability,
    fixed_point,
    fixed_point_at_gr,
    fixed_points,
    linearized_map,
)
from pipeline.bslip.model import ltp_height_bounds, ltp_speed, paper_seeds, total_energy
from pipeline.bslip.options import SolverOptions
from pipeline.bslip.poincare import MapResult, ResidualResult, poincare_map, symmetric_residual
from pipeline.bslip.simulate import Trajectory, simulate, simulate_fixed_point
from pipeline.bslip.units import BirdScale
from pipeline.bslip.variational import exact_jacobian

__all__ = [
    "GRAVITY_M_S2",
    "BirdScale",
    "FixedPointResult",
    "FixedPointSet",
    "MapResult",
    "ResidualResult",
    "SolverOptions",
    "Trajectory",
    "classify_stability",
    "exact_jacobian",
    "fixed_point",
    "fixed_point_at_gr",
    "fixed_points",
    "linearized_map",
    "ltp_height_bounds",
    "ltp_speed",
    "paper_seeds",
    "poincare_map",
    "simulate",
    "simulate_fixed_point",
    "symmetric_residual",
    "total_energy",
]
