"""Physical constants shared by the pipeline and the solver."""

#: Gravitational acceleration (m/s²) used for body weight, k̂, GR and ψ and by the
#: solver's SI conversion. The stages take it from ``[com] gravity_m_s2`` (same default).
GRAVITY_M_S2 = 9.81
