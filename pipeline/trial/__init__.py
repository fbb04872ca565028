"""The trial model: ``trial.json`` read, checked and resolved; reads no data file.

:mod:`.model` holds the :class:`Trial` and :class:`PlateSpec` containers,
:mod:`.checks` the checks of the description (schema, units by range, rotations,
paths), :mod:`.load` reading a folder. The names below are the public API.
"""

from pipeline.trial.checks import description_problems, trial_file_paths
from pipeline.trial.load import find_trials, load_trial, read_trial_json, trial_problems
from pipeline.trial.model import (
    BIRD_MASS_RANGE_KG,
    CORNER_AGREEMENT_M,
    DEFAULT_PLATE_ROTATION,
    MIRROR_ABOUT_Y,
    PLATE_SIZE_MAX_M,
    SENSOR_DEPTH_MAX_M,
    TRIAL_FILE,
    PlateSpec,
    Trial,
    build_trial,
    plate_geometry_from_corners,
    resolve_inside,
)

__all__ = [
    "BIRD_MASS_RANGE_KG",
    "CORNER_AGREEMENT_M",
    "DEFAULT_PLATE_ROTATION",
    "MIRROR_ABOUT_Y",
    "PLATE_SIZE_MAX_M",
    "SENSOR_DEPTH_MAX_M",
    "TRIAL_FILE",
    "PlateSpec",
    "Trial",
    "build_trial",
    "description_problems",
    "find_trials",
    "load_trial",
    "plate_geometry_from_corners",
    "read_trial_json",
    "resolve_inside",
    "trial_file_paths",
    "trial_problems",
]
