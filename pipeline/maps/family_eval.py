"""Scan evaluator: periodic orbits of a BSLIP-family member over (k̂, φ0 | α0, Ê).

At each point of the scan engine's grid (docs/scan.md) the third axis is the orbit's energy
Ê at the LTP — a label of the orbit, not a parameter of the section — and the damping ĉ
that balances the member's lengthening ε (and stiffness change η) is solved for with the
orbit (:func:`pipeline.bslip.family.fixed_point.balanced_fixed_point`). So the map is the
family's counterpart of the conservative Fig. 4 and can be laid over it point by point.

Seeds: the conservative orbit at the same point from the maps' exhaustive symmetric search
(:func:`pipeline.maps.periodic.search_points` with ``search = "exhaustive"``, its highest
fixed point, what the conservative map reports). A point without a conservative orbit has
status ``no_conservative_seed``: the family's domain is searched where the conservative
model has one, which is the comparison asked of it (a variant orbit with no conservative
orbit at the same (k̂, angle, Ê) is not looked for).

Usage::

    groundrun map --evaluator pipeline.maps.family_eval:evaluate_chunk --n 24 --out fam24.nc

Options (``options`` dict, JSON): ``epsilon`` (0.07), ``eta`` (0), ``profile`` ("angle"),
``tau_hat`` (2.0); none come from the settings file, so ``options_from_settings`` returns
the defaults.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.bslip import constants as C
from pipeline.bslip.family.fixed_point import balanced_fixed_point
from pipeline.bslip.family.model import FamilyParams
from pipeline.maps.periodic import search_points


def _source_digest() -> str:
    package = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for folder in (package / "bslip" / "family", package / "bslip", package / "maps"):
        for path in sorted(folder.glob("*.py")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


#: This module's revision plus a digest of the family, the conservative solver and the maps.
VERSION = f"1+src.{_source_digest()}"

DEFAULT_OPTIONS: dict[str, Any] = {"epsilon": 0.07, "eta": 0.0, "profile": "angle", "tau_hat": 2.0}

VARIABLES: dict[str, dict[str, str]] = {
    "exists": {"units": "1", "long_name": "a balanced grounded-running orbit exists"},
    "status": {"units": "1", "long_name": "ok or why there is no orbit"},
    "c_hat": {"units": "1", "long_name": "balancing leg damping c/(m omega0)"},
    "x_rel_hat": {"units": "1", "long_name": "fixed point: LTP x_rel_hat*"},
    "y_hat": {"units": "1", "long_name": "fixed point: LTP height y_hat*"},
    "gr": {"units": "1", "long_name": "fixed point: forward speed at the LTP (GR)"},
    "memory": {
        "units": "rad or 1",
        "long_name": "stance leg's TD angle (angle law) or time since TD",
    },
    "psi": {"units": "1", "long_name": "leg compression at the LTP (rest length - length)"},
    "period": {"units": "1", "long_name": "step period"},
    "contact_time": {"units": "1", "long_name": "stance time of one leg"},
    "double_support_time": {"units": "1", "long_name": "double-support time"},
    "work_actuator": {"units": "1", "long_name": "actuator work per step (= damper loss)"},
    "abs_lambda": {"units": "1", "long_name": "max |eigenvalue| of DP (4x4)"},
    "stability": {"units": "1", "long_name": "stability type"},
    "closure": {"units": "1", "long_name": "max |P(z) - z|"},
    "iterations": {"units": "1", "long_name": "Newton iterations"},
    "conservative_exists": {"units": "1", "long_name": "conservative orbit at this point"},
    "conservative_abs_lambda": {"units": "1", "long_name": "conservative max |eigenvalue|"},
    "conservative_stability": {"units": "1", "long_name": "conservative stability type"},
}
for _i in range(1, 5):
    VARIABLES[f"lambda{_i}_re"] = {"units": "1", "long_name": f"eigenvalue {_i} of DP, real part"}
    VARIABLES[f"lambda{_i}_im"] = {"units": "1", "long_name": f"eigenvalue {_i} of DP, imag part"}

_FLOATS = (
    "c_hat", "x_rel_hat", "y_hat", "gr", "memory", "psi", "period", "contact_time",
    "double_support_time", "work_actuator", "abs_lambda", "closure", "conservative_abs_lambda",
    *[f"lambda{i}_{part}" for i in range(1, 5) for part in ("re", "im")],
)  # fmt: skip


def options_from_settings(settings: Any) -> dict[str, Any]:
    """The member's defaults (:data:`DEFAULT_OPTIONS`); nothing is read from the settings."""
    return dict(DEFAULT_OPTIONS)


def _member(k_hat: float, options: dict[str, Any]):

    opts = {**DEFAULT_OPTIONS, **(options or {})}
    return FamilyParams(
        float(k_hat),
        epsilon=float(opts["epsilon"]),
        eta=float(opts["eta"]),
        profile=str(opts["profile"]),
        tau_hat=float(opts["tau_hat"]),
    )


def evaluate_chunk(points: np.ndarray, *, policy: str, options: dict[str, Any]) -> dict[str, np.ndarray]:  # fmt: skip
    """Balanced family orbits at rows (k̂, angle rad, Ê); see the module docstring.

    Returns
    -------
    dict of str to ndarray, each of shape (n,)
        :data:`VARIABLES`. Points are independent (no warm start).
    """

    points = np.ascontiguousarray(points, dtype=np.float64)
    n = points.shape[0]
    base = search_points(points, policy=policy, options={"maps": {"search": "exhaustive"}})
    out: dict[str, np.ndarray] = {name: np.full(n, np.nan) for name in _FLOATS}
    status = np.empty(n, dtype=object)
    stability = np.empty(n, dtype=object)
    iterations = np.zeros(n, dtype=np.int64)
    for i in range(n):
        k_hat, angle, energy = points[i]
        angle_deg = math.degrees(angle)
        stability[i] = "none"
        if not base["exists"][i]:
            status[i] = "no_conservative_seed"
            continue
        params = _member(k_hat, options)
        fp = balanced_fixed_point(
            params, policy=policy, angle_deg=angle_deg, energy_hat=float(energy),
            conservative=(base["x_rel_hat"][i], base["y_hat"][i], base["gr"][i]),
        )  # fmt: skip
        status[i] = fp.status
        iterations[i] = fp.iterations
        if fp.status != C.OK:
            continue
        stability[i] = fp.stability
        out["c_hat"][i] = fp.params.c_hat
        out["x_rel_hat"][i], out["y_hat"][i], out["gr"][i], out["memory"][i] = fp.z
        for name in ("psi", "period", "contact_time", "double_support_time", "work_actuator",
                     "abs_lambda", "closure"):  # fmt: skip
            out[name][i] = getattr(fp, name)
        for j, lam in enumerate(fp.eigenvalues[:4]):
            out[f"lambda{j + 1}_re"][i] = lam.real
            out[f"lambda{j + 1}_im"][i] = lam.imag
    out["status"] = status.astype(str)
    out["stability"] = stability.astype(str)
    out["exists"] = out["status"] == C.OK
    out["iterations"] = iterations
    out["conservative_exists"] = np.asarray(base["exists"], dtype=bool)
    out["conservative_abs_lambda"] = np.asarray(base["abs_lambda"], dtype=float)
    out["conservative_stability"] = np.asarray(base["stability"]).astype(str)
    return out
