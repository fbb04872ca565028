"""Stick-figure animation: the ground under the run, frames, GIF and MP4 files."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from pipeline.perturb.animation import (
    animate,
    central_periodic_index,
    ground_profile,
    render_frames,
)
from pipeline.perturb.experiment import RunOptions, steps_to_fall
from pipeline.perturb.rules import Rules


@pytest.fixture(scope="module")
def recorded():
    return steps_to_fall(
        5.3, energy_hat=10.0, phi0_deg=65.0, height_fraction=0.1, rules=Rules(max_steps=3),
        options=RunOptions(), record=True,
    )  # fmt: skip


def test_ground_profile_has_the_hole_at_the_first_foothold(recorded):
    x, y = ground_profile(recorded.record, 5.3)
    assert np.all(np.diff(x) >= 0)
    assert y.min() == pytest.approx(-0.53) and y.max() == 0.0
    # the hole spans the first touch-down's foot position
    first_foot = recorded.record.event_aux[recorded.record.event_kind == 1][0, 0]
    inside = (x[:-1] <= first_foot) & (x[1:] >= first_foot) & (y[:-1] < 0)
    assert inside.any()


def test_frames_cover_the_run_at_the_requested_rate(recorded):
    frames = render_frames(recorded, fps=4, time_per_second=4.0, max_steps=1, size_px=(160, 90))
    steps_at = recorded.record.event_time[recorded.record.event_kind == 7]
    assert len(frames) == int(np.ceil(steps_at[0])) + 1
    assert frames[0].shape == (90, 160, 3) and frames[0].dtype == np.uint8
    assert not np.array_equal(frames[0], frames[-1])  # the figure moves


def test_gif_and_mp4_are_written(recorded, tmp_path):
    info = animate(recorded, tmp_path / "run.gif", fps=4, time_per_second=4.0, max_steps=1)
    with Image.open(info["gif"]) as image:
        assert image.n_frames == info["frames"]
    if info["mp4"] is not None:
        import cv2

        capture = cv2.VideoCapture(info["mp4"])
        assert capture.isOpened() and int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == info["frames"]
        capture.release()
    assert not list(tmp_path.glob(".*tmp*"))  # atomic: no temporary files left


def test_an_unrecorded_run_cannot_be_animated():
    r = steps_to_fall(
        5.3, energy_hat=10.0, phi0_deg=65.0, rules=Rules(max_steps=2), options=RunOptions()
    )
    with pytest.raises(ValueError, match="record"):
        render_frames(r, fps=4, time_per_second=4.0, max_steps=1)


def test_central_periodic_point_is_measured_in_axis_fractions():
    # along a long axis two steps off the centre (2/20) is nearer than one step along a short one (1/2)
    mask = np.zeros((21, 3, 2), dtype=bool)
    mask[8, 1, 0] = mask[12, 1, 0] = True  # their centre: (10, 1, 0)
    mask[10, 0, 0] = mask[10, 2, 0] = True
    assert np.argwhere(mask).mean(axis=0).tolist() == [10.0, 1.0, 0.0]
    assert central_periodic_index(mask) == (8, 1, 0)  # the first of the two nearest, in C order
    assert central_periodic_index(np.zeros((2, 2, 2), dtype=bool)) is None
