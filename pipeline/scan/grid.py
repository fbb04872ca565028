"""The parameter grid of a scan and its cutting into chunks.

A scan covers a regular grid over the three parameters of the dimensionless
BSLIP model (Andrada et al. 2013, section 2.2 and 2.3.2): the dimensionless
stiffness k̂ (= the leg rest length l̂0), the leg-placement angle -- the aperture
angle φ0 between the legs (fixed-aperture policy) or the angle of attack α0
(fixed-angle-of-attack policy), section 2.3.1 -- and the dimensionless system
energy Ê. The paper scans k̂ 2-10, φ0 45-80°, Ê 1.5-15 on 24³ and 100³ samples
(sections 2.3.2 and 3.2).

Each axis holds ``numpy.linspace(start, stop, count)`` (both ends included).
The points are numbered in C order over (k̂, angle, Ê) -- Ê varies fastest -- and
cut into consecutive runs of ``chunk_points`` points. The chunks depend only
on the grid and the chunk size, never on the number of workers, so that every
backend evaluates exactly the same chunks in exactly the same order.

Angles are in degrees at the user's edge (``phi0_deg``/``alpha0_deg``
coordinates, :class:`Grid` ranges) and in radians in the points handed to
evaluators.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.errors import DataError, UsageError
from pipeline.validation import check_option, check_range

#: The two leg-placement policies of section 2.3.1 and the name of the angle axis of each.
POLICIES: dict[str, str] = {"aperture": "phi0_deg", "attack": "alpha0_deg"}

#: The paper's fixed-aperture domain (section 2.3.2): k̂ 2-10, φ0 45-80°, Ê 1.5-15.
PAPER_DOMAIN: dict[str, tuple[float, float]] = {
    "k_hat": (2.0, 10.0),
    "phi0_deg": (45.0, 80.0),
    "energy_hat": (1.5, 15.0),
}


@dataclass(frozen=True)
class Axis:
    """One grid axis: ``count`` points from ``start`` to ``stop``, both included.

    Parameters
    ----------
    name : str
        ``"k_hat"``, ``"phi0_deg"``, ``"alpha0_deg"`` or ``"energy_hat"``.
    start, stop : float
        First and last value (degrees for the angle axes, dimensionless otherwise).
    count : int
        Number of points (>= 1; a single point needs ``start == stop``).

    Examples
    --------
    >>> Axis("k_hat", 2.0, 10.0, 5).values()
    array([ 2.,  4.,  6.,  8., 10.])
    """

    name: str
    start: float
    stop: float
    count: int

    def values(self) -> np.ndarray:
        """The axis values, ``numpy.linspace(start, stop, count)``, shape (count,)."""
        return np.linspace(self.start, self.stop, self.count)


@dataclass(frozen=True)
class Grid:
    """A regular (k̂, angle, Ê) grid for one leg-placement policy.

    Build it with :func:`make_grid`, which validates the ranges.

    Parameters
    ----------
    policy : {"aperture", "attack"}
        Fixed aperture angle φ0 or fixed angle of attack α0 (section 2.3.1).
    axes : tuple of Axis
        ``(k_hat, phi0_deg | alpha0_deg, energy_hat)``.
    """

    policy: str
    axes: tuple[Axis, Axis, Axis]

    @property
    def angle_name(self) -> str:
        """``"phi0_deg"`` (aperture) or ``"alpha0_deg"`` (attack)."""
        return self.axes[1].name

    @property
    def dims(self) -> tuple[str, str, str]:
        """The dataset dimensions, ``("k_hat", angle_name, "energy_hat")``."""
        return tuple(axis.name for axis in self.axes)

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(n_k_hat, n_angle, n_energy)``."""
        return tuple(axis.count for axis in self.axes)

    @property
    def n_points(self) -> int:
        """Total number of grid points."""
        return math.prod(self.shape)

    def coords(self) -> dict[str, np.ndarray]:
        """Axis values by dimension name (angles in degrees)."""
        return {axis.name: axis.values() for axis in self.axes}

    def points(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """The points with flat (C-order) indices ``start .. stop-1``.

        Parameters
        ----------
        start, stop : int
            Flat index range; ``stop`` defaults to :attr:`n_points`.

        Returns
        -------
        ndarray, shape (stop - start, 3)
            Columns ``k_hat`` (1), angle (**radians**), ``energy_hat`` (1).

        Examples
        --------
        >>> grid = make_grid(k_hat=(2, 4), angle_deg=(90, 90), energy_hat=(5, 6), counts=(2, 1, 2))
        >>> grid.points()
        array([[2.        , 1.57079633, 5.        ],
               [2.        , 1.57079633, 6.        ],
               [4.        , 1.57079633, 5.        ],
               [4.        , 1.57079633, 6.        ]])
        """
        stop = self.n_points if stop is None else stop
        flat = np.arange(start, stop)
        i, j, k = np.unravel_index(flat, self.shape)
        k_hat, angle_deg, energy = (axis.values() for axis in self.axes)
        return np.column_stack([k_hat[i], np.deg2rad(angle_deg)[j], energy[k]])

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (inverse of :func:`grid_from_dict`)."""
        return {
            "policy": self.policy,
            "axes": [
                {"name": a.name, "start": a.start, "stop": a.stop, "count": a.count}
                for a in self.axes
            ],
        }

    def fingerprint(self) -> str:
        """SHA-256 (hex) of the canonical JSON of :meth:`to_dict`; stable across runs and machines."""
        return _digest(self.to_dict())


def make_grid(
    *,
    k_hat: tuple[float, float],
    angle_deg: tuple[float, float],
    energy_hat: tuple[float, float],
    counts: int | tuple[int, int, int],
    policy: str = "aperture",
    source: str = "argument",
) -> Grid:
    """Validate ranges and counts and return a :class:`Grid`.

    Parameters
    ----------
    k_hat : (float, float)
        Dimensionless stiffness range (> 0).
    angle_deg : (float, float)
        φ0 (aperture) or α0 (attack) range in degrees, inside (0, 180).
    energy_hat : (float, float)
        Dimensionless energy range (> 0).
    counts : int or (int, int, int)
        Points per axis (one number for all three).
    policy : {"aperture", "attack"}
    source : str
        Named in error messages (``"argument"``, a file name).

    Returns
    -------
    Grid

    Raises
    ------
    DataError
        For a reversed range, a non-positive value, or a count below 1.

    Examples
    --------
    >>> make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=24).shape
    (24, 24, 24)
    >>> make_grid(k_hat=(10, 2), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=24)
    Traceback (most recent call last):
    ...
    pipeline.errors.DataError: argument: key 'k_hat': range must run from low to high; got 10 .. 2
    """

    check_option(policy, tuple(POLICIES), name="policy", source=source)
    if isinstance(counts, int | np.integer):
        counts = (int(counts),) * 3
    counts = tuple(counts)
    if len(counts) != 3:
        raise DataError(source, f"need three counts, got {len(counts)}", where="key 'counts'")
    names = ("k_hat", POLICIES[policy], "energy_hat")
    ranges = (k_hat, angle_deg, energy_hat)
    limits = {"k_hat": (0.0, None), "energy_hat": (0.0, None)}
    limits[names[1]] = (0.0, 180.0)
    axes = []
    for name, bounds, count in zip(names, ranges, counts):
        if len(bounds) != 2:
            raise DataError(source, f"need two ends, got {len(bounds)}", where=f"key {name!r}")
        low, high = limits[name]
        start, stop = (
            check_range(
                value,
                name=name,
                low=low,
                high=high,
                low_inclusive=False,
                high_inclusive=False,
                source=source,
            )
            for value in bounds
        )
        if stop < start:
            raise DataError(
                source,
                f"range must run from low to high; got {start:g} .. {stop:g}",
                where=f"key {name!r}",
            )
        if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
            raise DataError(
                source, f"count must be an integer >= 1; got {count!r}", where=f"key 'n_{name}'"
            )
        if count == 1 and start != stop:
            raise DataError(
                source,
                f"a single point needs equal ends; got {start:g} .. {stop:g}",
                where=f"key {name!r}",
            )
        if count > 1 and start == stop:
            raise DataError(
                source,
                f"{count} points need distinct ends; got {start:g} twice",
                where=f"key {name!r}",
            )
        axes.append(Axis(name, start, stop, int(count)))
    return Grid(policy, tuple(axes))


def grid_from_dict(description: Mapping[str, Any], *, source: str = "grid") -> Grid:
    """Rebuild a :class:`Grid` from :meth:`Grid.to_dict` (e.g. a manifest or dataset attribute).

    Examples
    --------
    >>> grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=3)
    >>> grid_from_dict(grid.to_dict()) == grid
    True
    """
    try:
        policy = description["policy"]
        axes = {a["name"]: a for a in description["axes"]}
        angle = axes[POLICIES[policy]]
        k_hat, energy = axes["k_hat"], axes["energy_hat"]
    except (KeyError, TypeError) as exc:
        raise DataError(
            source, f"not a grid description (missing {exc})", where="key 'grid'"
        ) from None
    return make_grid(
        k_hat=(k_hat["start"], k_hat["stop"]),
        angle_deg=(angle["start"], angle["stop"]),
        energy_hat=(energy["start"], energy["stop"]),
        counts=(k_hat["count"], angle["count"], energy["count"]),
        policy=policy,
        source=source,
    )


@dataclass(frozen=True)
class Chunk:
    """A run of consecutive grid points, evaluated in order by one task.

    Parameters
    ----------
    index : int
        Chunk number (0-based).
    start, stop : int
        Flat point indices ``start .. stop-1`` (C order over the grid).
    """

    index: int
    start: int
    stop: int

    @property
    def n_points(self) -> int:
        """Number of grid points in the chunk."""
        return self.stop - self.start


def chunks(grid: Grid, chunk_points: int) -> list[Chunk]:
    """Cut ``grid`` into chunks of ``chunk_points`` consecutive points (the last may be shorter).

    Depends only on the grid size and ``chunk_points`` (setting ``scan.chunk_points``).

    Examples
    --------
    >>> grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(2, 2, 3))
    >>> [(c.start, c.stop) for c in chunks(grid, 5)]
    [(0, 5), (5, 10), (10, 12)]
    """
    if (
        isinstance(chunk_points, bool)
        or not isinstance(chunk_points, int | np.integer)
        or chunk_points < 1
    ):
        raise DataError(
            "settings",
            f"must be an integer >= 1; got {chunk_points!r}",
            where="key 'scan.chunk_points'",
        )
    n = grid.n_points
    return [
        Chunk(i, start, min(start + chunk_points, n))
        for i, start in enumerate(range(0, n, chunk_points))
    ]


def _digest(obj: Any) -> str:
    canonical = json.dumps(obj, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


# Bytes a scan holds per grid point and variable: float64 chunk results plus the
# assembled dataset's copy of them (pipeline.scan.store assembles in memory).
_BYTES_PER_VALUE = 8 * 2


def scan_memory_bytes(grid: Grid, n_variables: int) -> int:
    """Estimated peak memory (bytes) of scanning ``grid`` with ``n_variables`` outputs per point.

    Parameters
    ----------
    grid : Grid
    n_variables : int
        Variables the evaluator returns (``EvaluatorSpec.variables``).

    Returns
    -------
    int
        ``n_points * n_variables * 16``: every variable as float64, once in the chunk
        results and once in the assembled dataset.
    """
    return grid.n_points * max(int(n_variables), 1) * _BYTES_PER_VALUE


def machine_memory_bytes() -> int | None:
    """Physical memory of this machine (bytes), or None where the OS does not say."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None


def check_scan_size(
    grid: Grid, n_variables: int, *, force: bool = False, memory_bytes: int | None = None
) -> int:
    """Refuse a scan whose estimated memory exceeds the machine's, unless ``force``.

    A typo such as ``--n 100000`` for ``--n 100`` is caught before any work instead
    of being killed by the kernel after taking all memory.

    Parameters
    ----------
    grid : Grid
    n_variables : int
        Variables per point (see :func:`scan_memory_bytes`).
    force : bool
        Run anyway (``groundrun map --force``).
    memory_bytes : int, optional
        The memory to compare with (default: :func:`machine_memory_bytes`).

    Returns
    -------
    int
        The estimate (bytes).

    Raises
    ------
    UsageError
        Naming the points, the estimate and the memory.
    """
    estimate = scan_memory_bytes(grid, n_variables)
    memory = machine_memory_bytes() if memory_bytes is None else memory_bytes
    if not force and memory is not None and estimate > memory:
        shape = " x ".join(str(n) for n in grid.shape)
        raise UsageError(
            f"a {shape} grid is {grid.n_points:.3g} points and needs about "
            f"{format_bytes(estimate)} of memory; this machine has {format_bytes(memory)}: "
            "reduce --n (points per axis), or --force to run it anyway"
        )
    return estimate


def format_bytes(n_bytes: float) -> str:
    """``n_bytes`` in binary units, three significant digits (``"24 GiB"``)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n_bytes < 1024 or unit == "PiB":
            return f"{n_bytes:.3g} {unit}"
        n_bytes /= 1024
    return f"{n_bytes:.3g} PiB"
