"""Measurement physics: force plates, x-ray reconstruction, synchronization, filters.

Pure functions on arrays and :class:`~pipeline.timeseries.TimeSeries` with keyword
options; nothing here reads a trial description or the settings.
"""
