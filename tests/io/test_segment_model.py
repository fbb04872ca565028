"""Segment models (JSON) read by pipeline/io/segment_table.py: schema, citation, mass fractions."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.segment_table import (
    ClusterSegment,
    FrameSegment,
    PointMass,
    load_segment_table,
)


def _model(segments, **extra):
    return {
        "schema_version": 1,
        "source": "test fixture (not a published table)",
        "segments": segments,
        **extra,
    }


def _write(tmp_path, obj, name="model.json"):
    path = tmp_path / name
    path.write_text(json.dumps(obj), encoding="utf-8")
    return path


TRUNK = {
    "name": "trunk",
    "mass_fraction": 0.9,
    "frame": {"proximal": "synsacrum", "distal": "caudal_cervical"},
    "com": {"along_fraction": 0.4, "normal_m": -0.02},
}
HEAD = {"name": "head", "mass_fraction": 0.1, "point": "beak_tip"}


def test_model_reads_frame_cluster_and_point_segments_with_its_citation(tmp_path):
    cluster = {
        "name": "pelvis",
        "mass_fraction": 0.05,
        "cluster": {
            "reference_m": {
                "hip_l": [0, 0, -0.01],
                "hip_r": [0, 0, 0.01],
                "synsacrum": [0.01, 0.01, 0],
            },
            "com_m": [0.0, -0.005, 0.0],
        },
    }
    trunk = {**TRUNK, "mass_fraction": 0.85}
    table = load_segment_table(_write(tmp_path, _model([trunk, cluster, HEAD])))
    assert table.citation == "test fixture (not a published table)"
    kinds = [type(s) for s in table.segments]
    assert kinds == [FrameSegment, ClusterSegment, PointMass]
    assert table.segments[0].normal_m == -0.02 and table.segments[0].along_fraction == 0.4
    assert table.roles == {"synsacrum", "caudal_cervical", "hip_l", "hip_r", "beak_tip"}


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        (lambda m: m.pop("source"), "(top level)", "'source' is a required property"),
        (
            lambda m: m["segments"][0].update(mass_fraction=0.5),
            "segments[].mass_fraction",
            "sum to 0.6",
        ),
        (
            lambda m: m["segments"][0]["com"].update(normal_fraction=0.1),
            "segments[0]",
            "",
        ),
        (
            lambda m: m["segments"][0]["frame"].update(proximal="Synsacrum"),
            "segments[0]",
            "",
        ),
    ],
)
def test_bad_model_is_one_line_naming_file_and_key(tmp_path, change, key, words):
    model = _model([dict(TRUNK, frame=dict(TRUNK["frame"]), com=dict(TRUNK["com"])), HEAD])
    change(model)
    path = _write(tmp_path, model)
    with pytest.raises(DataError) as caught:
        load_segment_table(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: key '{key}'") and words in message and "\n" not in message


def test_collinear_cluster_is_refused(tmp_path):
    cluster = {
        "name": "trunk",
        "mass_fraction": 1.0,
        "cluster": {
            "reference_m": {"a": [0, 0, 0], "b": [1, 0, 0], "c": [2, 0, 0]},
            "com_m": [0, 0, 0],
        },
    }
    path = _write(tmp_path, _model([cluster]))
    with pytest.raises(DataError, match=r"key 'segments\[0\].cluster.reference_m': .*collinear"):
        load_segment_table(path)


def test_cluster_of_two_landmarks_is_refused(tmp_path):
    cluster = {
        "name": "trunk",
        "mass_fraction": 1.0,
        "cluster": {"reference_m": {"a": [0, 0, 0], "b": [1, 0, 0]}, "com_m": [0, 0, 0]},
    }
    with pytest.raises(DataError, match=r"key 'segments\[0\]'"):
        load_segment_table(_write(tmp_path, _model([cluster])))


def test_model_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "model.json"
    path.write_bytes("\ufeff".encode() + json.dumps(_model([TRUNK, HEAD])).encode())
    assert len(load_segment_table(path).segments) == 2


def test_model_that_is_not_json_names_the_line(tmp_path):
    path = tmp_path / "model.json"
    path.write_text('{"schema_version": 1,\n "source": }', encoding="utf-8")
    with pytest.raises(DataError, match=r"model.json: line 2, column"):
        load_segment_table(path)


def test_csv_table_still_reads_as_before():
    table = load_segment_table("builtin:synthetic_quail")
    assert table.citation is None
    assert np.isclose(sum(s.mass_fraction for s in table.segments), 1.0)
