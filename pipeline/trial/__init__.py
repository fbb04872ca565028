"""The trial model: ``trial.json`` read, checked and resolved; reads no data file.

:mod:`.model` holds the :class:`Trial` and :class:`PlateSpec` containers,
:mod:`.checks` the checks of the description (schema, units by range, rotations,
paths), :mod:`.lab` a lab's description (``lab.json``) and
its resolution into a trial's, :mod:`.load` reading a folder. The names below are the public API.
"""

from pipeline.trial.checks import description_problems, trial_file_paths
from pipeline.trial.lab import LAB_FILE, ResolvedDescription, find_lab_file, resolve_description
from pipeline.trial.load import (
    find_trials,
    load_trial,
    read_trial_json,
    resolve_trial,
    trial_problems,
)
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
    "LAB_FILE",
    "MIRROR_ABOUT_Y",
    "PLATE_SIZE_MAX_M",
    "SENSOR_DEPTH_MAX_M",
    "TRIAL_FILE",
    "PlateSpec",
    "ResolvedDescription",
    "Trial",
    "build_trial",
    "description_problems",
    "find_lab_file",
    "find_trials",
    "load_trial",
    "plate_geometry_from_corners",
    "read_trial_json",
    "resolve_description",
    "resolve_inside",
    "resolve_trial",
    "trial_file_paths",
    "trial_problems",
]
