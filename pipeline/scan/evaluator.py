"""The evaluator contract: what the scan engine runs at every grid point.

An evaluator is a module-level function named by an importable path
``"package.module:function"`` (so that it pickles by name to any worker) plus a
JSON-serializable ``options`` dict::

    def evaluate_chunk(points, *, policy, options):
        '''points: ndarray (n, 3) of (k_hat, angle_rad, energy_hat) rows.'''
        ...
        return {"y_hat": ndarray (n,), "status": ndarray (n,) of str, ...}

Rules an evaluator follows:

- ``points`` has shape (n, 3): column 0 is k̂, column 1 the leg angle in
  **radians** (φ0 for ``policy="aperture"``, α0 for ``policy="attack"``),
  column 2 is Ê. The rows come in the grid's C order (Ê fastest), and the
  evaluator must treat them in that order: it may warm-start a point from the
  previous converged point *of the same call*, never from anything outside
  it, so the result depends only on the chunk, not on the worker or backend.
- It returns a dict of 1-D arrays of length n, each of dtype bool, integer,
  float or string (``str`` arrays, e.g. statuses). Complex values are
  returned as separate real and imaginary float variables
  (``lambda1_re``, ``lambda1_im``). Every call returns the same names and
  kinds. Names starting with ``"__"`` are reserved for the engine.
- Failures at a point are values (a status string, NaN), never exceptions; an
  exception means a bug and fails the chunk.
- It is deterministic: the same points, policy and options give bit-identical
  arrays in any process.

The evaluator's module defines

- ``VERSION`` (str, required): changes whenever results may change. It
  enters the scan's manifest, so chunks of a changed solver never mix with old
  ones; workers check it too, so a cluster with another installed version is
  refused.
- ``VARIABLES`` (dict of name to attribute dict, optional): NetCDF attributes
  (``units``, ``long_name``) of the returned variables.
- ``options_from_settings(settings) -> dict`` (optional): the options the CLI
  passes, read from :class:`pipeline.settings.Settings` (tolerances etc.).
"""

from __future__ import annotations

import functools
import importlib
import json
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from pipeline.errors import GroundrunError

#: Short names accepted by :func:`resolve_evaluator` (and the CLI's ``--evaluator``).
EVALUATOR_ALIASES: dict[str, str] = {
    "admissible": "pipeline.scan.admissible:evaluate_chunk",
    "periodic": "pipeline.maps.periodic:evaluate_chunk",
    "fixed-point": "pipeline.scan.fixed_point_eval:evaluate_chunk",
}

RESERVED_PREFIX = "__"


class EvaluatorError(GroundrunError):
    """An evaluator that cannot be imported, lacks ``VERSION``, or breaks the contract."""


@dataclass(frozen=True)
class EvaluatorSpec:
    """An evaluator resolved in the client: its path, version and options.

    Parameters
    ----------
    path : str
        ``"module:function"``.
    version : str
        The module's ``VERSION``.
    options : dict
        JSON-serializable options passed to every call.
    variables : dict
        NetCDF attributes per returned variable (the module's ``VARIABLES``).
    """

    path: str
    version: str
    options: dict[str, Any] = field(default_factory=dict)
    variables: dict[str, dict[str, str]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "version": self.version, "options": self.options}


def _split(path: str) -> tuple[str, str]:
    module_name, sep, function_name = path.partition(":")
    if not sep or not module_name or not function_name:
        raise EvaluatorError(f"evaluator {path!r}: expected 'package.module:function'")
    return module_name, function_name


@functools.cache
def load_evaluator(path: str) -> tuple[ModuleType, Any]:
    """Import ``"module:function"`` once per process: (module, function), checked for ``VERSION``.

    Raises
    ------
    EvaluatorError
        If the module cannot be imported, lacks the function or a ``VERSION`` string.
    """
    module_name, function_name = _split(path)
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise EvaluatorError(
            f"evaluator {path!r}: cannot import module {module_name!r} ({exc})"
        ) from None
    function = getattr(module, function_name, None)
    if not callable(function):
        raise EvaluatorError(
            f"evaluator {path!r}: module {module_name!r} has no function {function_name!r}"
        )
    version = getattr(module, "VERSION", None)
    if not isinstance(version, str) or not version:
        raise EvaluatorError(
            f"evaluator {path!r}: module {module_name!r} defines no VERSION string"
        )
    return module, function


def resolve_evaluator(
    path: str, *, options: Mapping[str, Any] | None = None, settings: Any = None
) -> EvaluatorSpec:
    """Import an evaluator and describe it.

    Parameters
    ----------
    path : str
        ``"module:function"`` or an alias of :data:`EVALUATOR_ALIASES`.
    options : dict, optional
        Options for every call. If omitted and ``settings`` is given, the
        module's ``options_from_settings(settings)`` provides them.
    settings : pipeline.settings.Settings, optional

    Returns
    -------
    EvaluatorSpec

    Raises
    ------
    EvaluatorError
        If the module or function is missing, ``VERSION`` is absent, or the
        options are not JSON-serializable.

    Examples
    --------
    >>> spec = resolve_evaluator("admissible")
    >>> spec.path, spec.options
    ('pipeline.scan.admissible:evaluate_chunk', {})
    """
    path = EVALUATOR_ALIASES.get(path, path)
    module, _ = load_evaluator(path)
    if options is None:
        from_settings = getattr(module, "options_from_settings", None)
        options = (
            from_settings(settings) if (from_settings is not None and settings is not None) else {}
        )
    options = dict(options)
    try:
        options = json.loads(json.dumps(options))
    except (TypeError, ValueError) as exc:
        raise EvaluatorError(
            f"evaluator {path!r}: options are not JSON-serializable ({exc})"
        ) from None
    variables = dict(getattr(module, "VARIABLES", {}) or {})
    return EvaluatorSpec(path, module.VERSION, options, variables)


def check_chunk_result(result: Any, n_points: int, *, path: str) -> dict[str, np.ndarray]:
    """Check an evaluator's return value against the contract and normalize it.

    Strings (``str`` or object arrays of ``str``) become numpy unicode arrays.

    Parameters
    ----------
    result : dict of str to array-like
    n_points : int
        Rows in the chunk.
    path : str
        The evaluator, for the message.

    Returns
    -------
    dict of str to ndarray, each of shape (n_points,)

    Raises
    ------
    EvaluatorError
        On a missing dict, wrong length, reserved name or unsupported dtype.

    Examples
    --------
    >>> out = check_chunk_result({"ok": [True, False], "status": np.array(["a", "bc"], dtype=object)}, 2, path="x:y")
    >>> out["status"].dtype
    dtype('<U2')
    """
    if not isinstance(result, Mapping) or not result:
        raise EvaluatorError(
            f"evaluator {path!r} returned {type(result).__name__}, not a non-empty dict of arrays"
        )
    checked = {}
    for name, values in result.items():
        if not isinstance(name, str) or not name or name.startswith(RESERVED_PREFIX):
            raise EvaluatorError(f"evaluator {path!r}: variable name {name!r} is not allowed")
        array = np.asarray(values)
        if array.dtype.kind == "O":
            if not all(isinstance(v, str) for v in array.ravel()):
                raise EvaluatorError(
                    f"evaluator {path!r}: variable {name!r} is an object array of non-strings"
                )
            array = array.astype(str)
        if array.dtype.kind not in "biufU":
            raise EvaluatorError(
                f"evaluator {path!r}: variable {name!r} has dtype {array.dtype}; use bool, int, float or str "
                "(complex as separate _re/_im floats)"
            )
        if array.shape != (n_points,):
            raise EvaluatorError(
                f"evaluator {path!r}: variable {name!r} has shape {array.shape}, expected ({n_points},)"
            )
        checked[name] = array
    return checked


def evaluate_chunk_task(
    path: str, version: str, points: np.ndarray, policy: str, options: dict[str, Any]
) -> tuple[dict[str, np.ndarray], float]:
    """Run one chunk on a worker: import, check ``VERSION``, evaluate, check the result.

    This is the function the backends submit; it is importable by name, so it
    pickles to any process or dask worker.

    Parameters
    ----------
    path : str
        ``"module:function"``.
    version : str
        The ``VERSION`` the client resolved; a worker with another one refuses.
    points : ndarray, shape (n, 3)
        ``(k_hat, angle_rad, energy_hat)`` rows in chunk order.
    policy : str
    options : dict

    Returns
    -------
    results : dict of str to ndarray, each (n,)
    seconds : float
        Wall time spent inside the evaluator (s).
    """
    module, function = load_evaluator(path)
    if module.VERSION != version:
        raise EvaluatorError(
            f"evaluator {path!r}: this worker has VERSION {module.VERSION!r}, the scan needs {version!r}"
        )
    began = time.perf_counter()
    result = function(points, policy=policy, options=options)
    seconds = time.perf_counter() - began
    return check_chunk_result(result, points.shape[0], path=path), seconds
