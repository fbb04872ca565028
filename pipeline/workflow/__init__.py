"""Trial folders and settings in, tables and figures out: the only layer that combines them.

Load and synchronize one trial (:mod:`~pipeline.workflow.load`), process it
(:mod:`~pipeline.workflow.process`), a batch, the outputs, the main job
(:mod:`~pipeline.workflow.run`), statistics, the overlay on the solver's map and
the check figures.
"""
