"""The solver's options: one frozen object for the ``[solver]`` settings.

:class:`SolverOptions` has one field per ``[solver]`` key (the packaged defaults and
their meaning: ``pipeline/default_settings.toml``, docs/bslip.md). Every user of the
solver's options -- the Python API's defaults, ``groundrun fixed-point``, ``groundrun
perturb``, the scan evaluators -- reads them through it, so the key list exists once.
Each field belongs to a group (:data:`GROUPS`); :meth:`SolverOptions.subset` picks the
keys of some groups, for an evaluator whose recorded options hold only what it uses.

Examples
--------
>>> options = SolverOptions.default()
>>> options.newton_tolerance, options.integrator_tolerances("fast")
(1e-09, (1e-11, 1e-12))
>>> options.with_overrides(min_psi=1.05, seed_count=None).min_psi
1.05
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

from pipeline.settings import default_settings
from pipeline.validation import check_option

#: Field groups, in field order: Newton, DP, seeding, acceptance, the two integration
#: paths' tolerances, the budgets of one step, the fixed-GR energy search.
GROUPS = ("newton", "jacobian", "seeds", "acceptance", "reference", "fast", "step", "gr")


def _field(group: str) -> Any:
    return dataclasses.field(metadata={"group": group})


@dataclasses.dataclass(frozen=True)
class SolverOptions:
    """The ``[solver]`` settings (dimensionless; time in 1/ω0).

    Attributes
    ----------
    newton_tolerance, newton_max_iterations, newton_fd_step
        Newton–Raphson on P(s) − s: convergence (max |P(s) − s|), iteration cap and the
        forward-difference step of its Jacobian (paper sec. 2.3.2: 1e-9).
    jacobian_scheme, jacobian_step
        Finite differences of the reported DP: "central" or "forward" (the paper's).
    seed_count, seed_base, seed_upper_margin
        The paper's seeding: starts spaced by powers of ``seed_base`` between the
        kinetic-energy bound and k̂ − ``seed_upper_margin``.
    closure_tolerance, min_psi
        Acceptance of a fixed point: |P(s) − s| <= closure_tolerance and ψ > min_psi.
    reference_rtol, reference_atol, fast_rtol, fast_atol
        Integrator tolerances of the scipy reference path and of the compiled path.
    max_step_time, max_step_size, max_integrator_steps, max_events
        Time bound, largest integrator step, step budget and event budget of one step.
    gr_energy_max, gr_energy_grid, gr_tolerance
        The energy search of a fixed point at prescribed GR.
    """

    newton_tolerance: float = _field("newton")
    newton_max_iterations: int = _field("newton")
    newton_fd_step: float = _field("newton")
    jacobian_scheme: str = _field("jacobian")
    jacobian_step: float = _field("jacobian")
    seed_count: int = _field("seeds")
    seed_base: float = _field("seeds")
    seed_upper_margin: float = _field("seeds")
    closure_tolerance: float = _field("acceptance")
    min_psi: float = _field("acceptance")
    reference_rtol: float = _field("reference")
    reference_atol: float = _field("reference")
    fast_rtol: float = _field("fast")
    fast_atol: float = _field("fast")
    max_step_time: float = _field("step")
    max_step_size: float = _field("step")
    max_integrator_steps: int = _field("step")
    max_events: int = _field("step")
    gr_energy_max: float = _field("gr")
    gr_energy_grid: int = _field("gr")
    gr_tolerance: float = _field("gr")

    @classmethod
    def keys(cls, *groups: str) -> tuple[str, ...]:
        """The ``[solver]`` keys of the given groups (all keys without any), in field order."""
        for group in groups:
            check_option(group, GROUPS, name="solver option group")
        return tuple(
            f.name for f in dataclasses.fields(cls) if not groups or f.metadata["group"] in groups
        )

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any]) -> SolverOptions:
        """From a settings object (its ``[solver]`` section)."""
        solver = settings["solver"]
        return cls(**{key: solver[key] for key in cls.keys()})

    @classmethod
    def default(cls) -> SolverOptions:
        """The packaged defaults (``pipeline/default_settings.toml``)."""
        return _default_options()

    def with_overrides(self, **values: Any) -> SolverOptions:
        """A copy with the given keys replaced; ``None`` values keep the current one."""
        changes = {key: value for key, value in values.items() if value is not None}
        return dataclasses.replace(self, **changes) if changes else self

    def with_integrator(self, path: str, *, rtol=None, atol=None, max_steps=None) -> SolverOptions:
        """A copy with the given tolerances (and, on the fast path, step budget) of ``path``.

        The solver's functions take ``rtol``, ``atol`` and ``max_steps`` for whichever path
        they run; these are ``fast_rtol`` ... or ``reference_rtol`` ... here. The scipy
        reference path has no step budget.
        """
        if check_option(path, ("fast", "reference"), name="path") == "fast":
            return self.with_overrides(
                fast_rtol=rtol, fast_atol=atol, max_integrator_steps=max_steps
            )
        return self.with_overrides(reference_rtol=rtol, reference_atol=atol)

    def map_keywords(self, path: str) -> dict[str, Any]:
        """The integration keywords of :func:`pipeline.bslip.poincare.map_raw` on ``path``.

        ``rtol``, ``atol``, ``max_step_time``, ``max_steps``, ``max_events``, ``max_step_size``.
        """
        rtol, atol = self.integrator_tolerances(path)
        return {
            "rtol": rtol,
            "atol": atol,
            "max_step_time": self.max_step_time,
            "max_steps": self.max_integrator_steps,
            "max_events": self.max_events,
            "max_step_size": self.max_step_size,
        }

    def integrator_tolerances(self, path: str) -> tuple[float, float]:
        """(rtol, atol) of the integration path "fast" or "reference"."""
        if check_option(path, ("fast", "reference"), name="path") == "fast":
            return self.fast_rtol, self.fast_atol
        return self.reference_rtol, self.reference_atol

    def subset(self, *groups: str) -> dict[str, Any]:
        """``{key: value}`` of the given groups' keys (see :data:`GROUPS`)."""
        return {key: getattr(self, key) for key in self.keys(*groups)}

    def to_dict(self) -> dict[str, Any]:
        """``{key: value}`` of every key."""
        return self.subset()


@functools.cache
def _default_options() -> SolverOptions:
    return SolverOptions.from_settings(default_settings())
