"""The BSLIP family: lengthening legs, changing stiffness and leg dampers (docs/bslip_family.md).

Beside the conservative BSLIP of :mod:`pipeline.bslip`, which stays the default: the
model (:mod:`.model`), its compiled and SciPy paths (:mod:`.fast`, :mod:`.reference`),
the Poincaré map on (x̂_rel, ŷ, x̂', m) (:mod:`.poincare`), fixed points and their
stability (:mod:`.fixed_point`), stance time courses (:mod:`.simulate`) and stance fits
(:mod:`.fit`). The scan evaluator, the figures and the guinea fowl live beside the maps
(:mod:`pipeline.maps.family_eval`, :mod:`pipeline.maps.family_figures`,
:mod:`pipeline.maps.running_birds`): bslip imports only the core.
"""
