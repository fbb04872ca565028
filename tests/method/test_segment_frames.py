"""Segment CoMs in local frames, rigid clusters and point masses (pipeline/method/com.py)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from pipeline.io.segment_table import (
    ClusterSegment,
    FrameSegment,
    PointMass,
    Segment,
    SegmentTable,
    load_segment_table,
)
from pipeline.method.com import cluster_com, kinematic_com, segment_com


def _lm(**points):
    return {k: np.atleast_2d(np.asarray(v, dtype=float)) for k, v in points.items()}


def test_bird_trunk_com_ventral_of_the_synsacrum_cervical_axis_is_exact():
    # axis pitched up by atan(0.03 / 0.06); the CoM 40 % along it and 2 cm ventral (below the axis)
    syn, cc = np.array([0.01, 0.10, 0.002]), np.array([0.07, 0.13, 0.002])
    trunk = FrameSegment("trunk", "synsacrum", "caudal_cervical", None, 1.0, 0.4, normal_m=-0.02)
    got = segment_com(_lm(synsacrum=syn, caudal_cervical=cc), trunk)[0]
    pitch = math.atan2(0.03, 0.06)
    length = math.hypot(0.06, 0.03)
    expected = syn + 0.4 * length * np.array([math.cos(pitch), math.sin(pitch), 0.0])
    expected += 0.02 * np.array([math.sin(pitch), -math.cos(pitch), 0.0])  # ventral: down-and-back
    np.testing.assert_allclose(got, expected, atol=1e-15)
    # the distance from the axis is the 2 cm asked for, and the point is below the axis
    along = (got - syn) @ (cc - syn) / length
    assert math.isclose(along, 0.4 * length, rel_tol=1e-12)
    assert math.isclose(
        np.linalg.norm(got - syn - along * (cc - syn) / length), 0.02, rel_tol=1e-12
    )


def test_normal_fraction_is_normal_metres_over_the_segment_length():
    lm = _lm(p=[0, 0, 0], d=[0.0, -0.05, 0.0])  # pointing down: the normal points forward (+x)
    by_fraction = FrameSegment("s", "p", "d", None, 1.0, 0.5, normal_fraction=0.2)
    by_metres = FrameSegment("s", "p", "d", None, 1.0, 0.5, normal_m=0.01)
    np.testing.assert_allclose(segment_com(lm, by_fraction), [[0.01, -0.025, 0.0]], atol=1e-15)
    np.testing.assert_allclose(segment_com(lm, by_fraction), segment_com(lm, by_metres), atol=1e-15)


def test_along_fraction_may_lie_beyond_either_landmark():
    lm = _lm(p=[1.0, 2.0, 3.0], d=[2.0, 2.0, 3.0])
    behind = FrameSegment("s", "p", "d", None, 1.0, -0.5)
    beyond = FrameSegment("s", "p", "d", None, 1.0, 1.25)
    np.testing.assert_allclose(segment_com(lm, behind), [[0.5, 2.0, 3.0]])
    np.testing.assert_allclose(segment_com(lm, beyond), [[2.25, 2.0, 3.0]])


def test_lateral_offset_of_a_two_landmark_frame_points_to_the_birds_right():
    lm = _lm(p=[0, 0, 0], d=[1.0, 0, 0])
    seg = FrameSegment("s", "p", "d", None, 1.0, 0.0, lateral_m=0.003)
    np.testing.assert_allclose(segment_com(lm, seg), [[0, 0, 0.003]])


def test_three_landmark_frame_takes_its_plane_from_the_third_landmark():
    # axis straight down; the third landmark to the right: e2 = +z, e3 = e1 x e2 = -x
    lm = _lm(p=[0, 0, 0], d=[0, -1.0, 0], q=[0, -0.5, 1.0])
    seg = FrameSegment("s", "p", "d", "q", 1.0, 0.5, normal_m=0.1, lateral_fraction=0.2)
    np.testing.assert_allclose(segment_com(lm, seg), [[-0.2, -0.5, 0.1]], atol=1e-15)


def test_frame_com_moves_rigidly_with_its_landmarks():
    rng = np.random.default_rng(3)
    seg = FrameSegment("s", "p", "d", "q", 1.0, 0.3, normal_m=-0.01, lateral_m=0.002)
    points = rng.normal(size=(3, 3))
    rotation = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
    shift = np.array([0.5, -0.2, 0.1])
    before = segment_com(_lm(p=points[0], d=points[1], q=points[2]), seg)[0]
    moved = points @ rotation.T + shift
    after = segment_com(_lm(p=moved[0], d=moved[1], q=moved[2]), seg)[0]
    np.testing.assert_allclose(after, rotation @ before + shift, atol=1e-13)


def test_cluster_com_follows_the_rigid_motion_of_its_landmarks():
    rng = np.random.default_rng(7)
    reference = rng.normal(scale=0.02, size=(4, 3))
    com = np.array([0.004, -0.012, 0.001])
    rotations = Rotation.random(5, random_state=11).as_matrix()
    shifts = rng.normal(size=(5, 3))
    measured = np.einsum("nij,kj->nki", rotations, reference) + shifts[:, None, :]
    expected = np.einsum("nij,j->ni", rotations, com) + shifts
    np.testing.assert_allclose(cluster_com(measured, reference, com), expected, atol=1e-12)
    measured[2, 1] = np.nan
    got = cluster_com(measured, reference, com)
    assert np.isnan(got[2]).all() and np.isfinite(got[[0, 1, 3, 4]]).all()


def test_cluster_segment_in_the_kinematic_com():
    reference = {
        "a": np.array([0.0, 0, 0]),
        "b": np.array([0.02, 0, 0]),
        "c": np.array([0, 0.01, 0]),
    }
    table = SegmentTable(
        (
            ClusterSegment("trunk", 0.5, reference, np.array([0.01, -0.01, 0.0])),
            PointMass("toe", "t", 0.5),
        ),
        "demo",
    )
    lm = _lm(a=[1.0, 0, 0], b=[1.02, 0, 0], c=[1.0, 0.01, 0], t=[0.0, 0.0, 0.0])
    np.testing.assert_allclose(kinematic_com(lm, table), [[0.505, -0.005, 0.0]], atol=1e-12)


def test_frame_segments_reproduce_the_csv_table_exactly():
    """The builtin CSV table written as a segment model gives the same kinematic CoM."""
    csv_table = load_segment_table("builtin:synthetic_quail")
    as_model = []
    for s in csv_table.segments:
        if s.distal_role:
            as_model.append(
                FrameSegment(
                    s.name, s.proximal_role, s.distal_role, None, s.mass_fraction, s.com_fraction
                )
            )
        else:
            as_model.append(PointMass(s.name, s.proximal_role, s.mass_fraction))
    rng = np.random.default_rng(0)
    lm = {role: rng.normal(size=(20, 3)) for role in csv_table.roles - {"trunk"}}
    lm["trunk"] = rng.normal(size=(20, 3, 3))
    np.testing.assert_allclose(
        kinematic_com(lm, SegmentTable(tuple(as_model), "model")),
        kinematic_com(lm, csv_table),
        atol=1e-14,
    )
    assert all(isinstance(s, Segment) for s in csv_table.segments)


def test_docs_segment_model_example_loads_and_places_the_trunk_ventrally(tmp_path):
    text = (Path(__file__).resolve().parents[2] / "docs" / "method.md").read_text(encoding="utf-8")
    block = text.split("## Segment models", 1)[1].split("```json", 1)[1].split("```", 1)[0]
    path = tmp_path / "quail_model.json"
    path.write_text(block, encoding="utf-8")
    table = load_segment_table(path)
    trunk = next(s for s in table.segments if s.name == "trunk")
    lm = _lm(synsacrum=[0.0, 0.10, 0.0], caudal_cervical=[0.05, 0.10, 0.0])
    centre = segment_com(lm, trunk)[0]
    assert 0.015 <= 0.10 - centre[1] <= 0.025  # 1.5-2.5 cm below a level axis
    json.loads(block)
