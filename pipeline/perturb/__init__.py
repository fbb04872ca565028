"""Steps to fall after a step-down/step-up perturbation (Andrada et al. 2013, sec. 2.3.2, 3.2; Fig. 3C, 5).

Modules (import them directly; nothing heavy is imported here):

- :mod:`pipeline.perturb.rules` — the experiment's open rules (``[perturb]`` settings), foothold heights.
- :mod:`pipeline.perturb.kernel` — the compiled run over per-foothold ground (numba).
- :mod:`pipeline.perturb.experiment` — :func:`~pipeline.perturb.experiment.steps_to_fall` and
  :func:`~pipeline.perturb.experiment.run_from_state`, the Python API of one run.
- :mod:`pipeline.perturb.scan_eval` — the scan-engine evaluator over a saved map's periodic points.
- :mod:`pipeline.perturb.map_scan` — :func:`~pipeline.perturb.map_scan.perturbation_scan` on the engine.
- :mod:`pipeline.perturb.summary` — the paper's bins, beside the paper's figures.
- :mod:`pipeline.perturb.sensitivity` — which rules move the result.
- :mod:`pipeline.perturb.plots` — Fig. 5A/5B; :mod:`pipeline.perturb.animation` — the Fig. 3 stick figure.

See ``docs/perturbations.md``.
"""
