"""Synthetic quail trials with known truth: the project's oracle (docs/synthetic_trials.md).

Modules, in the order a trial is made: :mod:`~pipeline.synth.draw` (a quail as the paper's,
Table 2), :mod:`~pipeline.synth.gait` (its dimensional BSLIP gait from the solver's fixed point),
:mod:`~pipeline.synth.skeleton` (a bird riding on it), :mod:`~pipeline.synth.imaging` (two distorted
x-ray cameras, calibration grids), :mod:`~pipeline.synth.forces` (plate volts), :mod:`~pipeline.synth.truth`
(what a perfect pipeline must recover), :mod:`~pipeline.synth.failures` (the ``--fail`` variants),
:mod:`~pipeline.synth.writers` (the lab's formats) and :mod:`~pipeline.synth.trials` (the whole chain).
Nothing heavy is imported here.
"""
