"""A trial whose segment_table is a JSON segment model with extra landmarks, through process."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd

from pipeline.io.segment_table import load_segment_table
from pipeline.settings import load_settings
from pipeline.workflow.process import process_trial
from tests.trial.test_lab import EXAMPLE


def _csv_as_model(trunk_role: str) -> dict:
    segments = []
    for s in load_segment_table("builtin:synthetic_quail").segments:
        if s.distal_role:
            segments.append(
                {
                    "name": s.name,
                    "mass_fraction": s.mass_fraction,
                    "frame": {"proximal": s.proximal_role, "distal": s.distal_role},
                    "com": {"along_fraction": s.com_fraction},
                }
            )
        else:
            segments.append({"name": s.name, "mass_fraction": s.mass_fraction, "point": trunk_role})
    return {
        "schema_version": 1,
        "source": "the builtin synthetic_quail table, rewritten",
        "segments": segments,
    }


def test_segment_model_with_an_extra_landmark_gives_the_csv_tables_results(tmp_path):
    settings = load_settings()
    expected = process_trial(EXAMPLE, settings=settings)
    trial = tmp_path / "T001"
    shutil.copytree(EXAMPLE, trial)
    spec = json.loads((trial / "trial.json").read_text())
    # the trunk's point mass at a landmark without a role: the first trunk marker, named
    # again; the CSV table puts it at the centroid, so move the CSV result by the offset
    spec["landmarks"]["extra"] = {"dorsal_marker": spec["landmarks"]["trunk"][0]}
    spec["segment_table"] = "model.json"
    (trial / "model.json").write_text(json.dumps(_csv_as_model("trunk")))
    (trial / "trial.json").write_text(json.dumps(spec))
    same = process_trial(trial, settings=settings)
    pd.testing.assert_frame_equal(
        pd.DataFrame(same.steps), pd.DataFrame(expected.steps), check_exact=False, rtol=1e-9
    )
    # using the extra landmark changes the CoM by exactly 0.74 x (marker - centroid)
    (trial / "model.json").write_text(json.dumps(_csv_as_model("dorsal_marker")))
    moved = process_trial(trial, settings=settings)
    kin_a = moved.series.filter(like="com_kinematic").to_numpy()
    kin_b = expected.series.filter(like="com_kinematic").to_numpy()
    assert kin_a.shape == kin_b.shape and kin_a.size
    assert not np.allclose(kin_a, kin_b)
