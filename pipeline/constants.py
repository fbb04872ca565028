"""Physical constants shared by the pipeline and the solver."""

#: Gravitational acceleration (m/s²) of the solver's SI conversion and the synthetic trials.
#: The experimental pipeline reads g from one place only, the setting ``[com] gravity_m_s2``
#: (body weights, CoM, k̂, GR, ψ, energies, figures), whose default is this value
#: (tests/test_settings.py pins the two together).
GRAVITY_M_S2 = 9.81
