"""The paper's method (Andrada et al. 2013, section 2.1): events, stances and legs, CoM, parameters.

Small modules of pure functions taking keyword arguments, never the settings.
"""
