"""load_trial_kinematics: trial.json's kinematics section → lab-frame landmark TimeSeries."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.io.mayacam import MayaCamCalibration, write_mayacam
from pipeline.io.xmalab import read_xmalab_3d
from pipeline.physics.xray.dlt import (
    CANONICAL,
    DLT_CONVENTION,
    PixelConvention,
    convert_pixels,
    dlt_from_mayacam,
    project,
)
from pipeline.physics.xray.grid_image import ideal_grid_points, radial_distort, render_grid_image
from pipeline.settings import load_settings
from pipeline.workflow.kinematics import load_trial_kinematics, resolve_landmarks
from tests.conftest import external_file

DATA = Path(__file__).parents[1] / "io" / "data" / "xray"
SETTINGS = load_settings()
H = 1760


def xmalab_spec(**overrides):
    spec = {
        "format": "xmalab",
        "points_2d": "xmalab_points2d_offsets.csv",
        "dlt_coefficients": "xmalab_dlt.csv",
        "frame_rate_hz": 1000.0,
        "first_frame": 1,
        "length_unit": "mm",
        "pixel_convention": {"origin": 0, "y_axis": "down", "distorted": False},
        "image_size_px": [[H, H], [H, H]],
    }
    spec.update(overrides)
    return spec


def write_xmalab_2d(path: Path, markers, xy) -> None:
    """XMALab's 2-D export layout (no offset columns), xy of shape (n_frames, n_markers, n_cameras, 2)."""
    n_frames, _, n_cameras, _ = xy.shape
    header = ",".join(
        f"{m}_cam{c + 1}_{a}" for m in markers for c in range(n_cameras) for a in "XY"
    )
    rows = [
        ",".join("NaN" if np.isnan(v) else f"{v:.12g}" for v in xy[f].ravel())
        for f in range(n_frames)
    ]
    path.write_text(header + "\n" + "\n".join(rows) + "\n")


def test_first_frame_sets_the_frame_numbers_on_the_documented_clock():
    # docs/trial_folder.md and docs/contracts.md: frame f is at (f - 1) / frame_rate_hz,
    # first_frame is the frame number of the file's first row.
    ts = load_trial_kinematics(
        DATA, xmalab_spec(first_frame=251), {"hip_l": "hipL"}, settings=SETTINGS
    )
    assert ts.info["frames"][0] == 251
    np.testing.assert_allclose(ts.time, (np.asarray(ts.info["frames"]) - 1) / 1000.0)
    assert ts.time[0] == pytest.approx(0.25)


def test_xmalab_2d_reconstructs_the_3d_export_in_metres():
    ts = load_trial_kinematics(
        DATA,
        xmalab_spec(),
        {"hip_l": "hipL", "knee_l": "kneeL", "leg": ["tmpL", "hipL"]},
        settings=SETTINGS,
    )
    truth = read_xmalab_3d(DATA / "xmalab_points3d.csv").xyz * 1e-3
    np.testing.assert_allclose(ts["hip_l"], truth[:, 0], atol=1e-12)
    np.testing.assert_allclose(ts["leg_2"], truth[:, 0], atol=1e-12)
    np.testing.assert_allclose(ts["leg_1"][:4], truth[:4, 2], atol=1e-12)
    np.testing.assert_allclose(ts.time, [0.0, 0.001, 0.002, 0.003, 0.004])
    assert (
        ts.unit("hip_l") == "m"
        and ts.unit("residual_hip_l") == "m"
        and ts.unit("gap_filled_hip_l") == "1"
    )
    assert ts["gap_filled_knee_l"].tolist() == [
        False,
        False,
        True,
        False,
        False,
    ]  # frame 3 not digitized
    assert np.isnan(ts["residual_knee_l"][2]) and np.isfinite(ts["knee_l"][2]).all()
    assert np.isnan(ts["leg_1"][4]).all()  # camera 2 missed tmpL at the last frame: an edge gap
    assert ts.info["gaps"]["leg_1"]["edges"] == [[5, 5]]
    assert np.nanmax(ts["residual_hip_l"]) < 1e-9
    assert ts.info["landmark_channels"] == {
        "hip_l": ["hip_l"],
        "knee_l": ["knee_l"],
        "leg": ["leg_1", "leg_2"],
    }
    assert ts.info["markers"]["leg_1"] == "tmpL"
    assert ts.info["frames"] == [1, 2, 3, 4, 5]
    assert len(ts.info["files"]["points_2d"]["sha256"]) == 64


@pytest.mark.parametrize(
    "convention", [PixelConvention(1, "up"), PixelConvention(1, "down"), PixelConvention(0, "up")]
)
def test_every_pixel_convention_gives_the_same_points(tmp_path, convention):
    from pipeline.io.xmalab import read_xmalab_2d

    points = read_xmalab_2d(DATA / "xmalab_points2d_offsets.csv")
    converted = convert_pixels(points.xy, source=CANONICAL, target=convention, image_height=H)
    write_xmalab_2d(tmp_path / "p.csv", points.markers, converted)
    shutil.copy(DATA / "xmalab_dlt.csv", tmp_path / "dlt.csv")
    spec = xmalab_spec(
        points_2d="p.csv",
        dlt_coefficients="dlt.csv",
        pixel_convention={
            "origin": convention.origin,
            "y_axis": convention.y_axis,
            "distorted": False,
        },
    )
    ts = load_trial_kinematics(tmp_path, spec, {"hip_l": "hipL"}, settings=SETTINGS)
    np.testing.assert_allclose(
        ts["hip_l"], read_xmalab_3d(DATA / "xmalab_points3d.csv").xyz[:, 0] * 1e-3, atol=1e-12
    )


def test_a_wrong_convention_gives_wrong_points_not_the_same(tmp_path):
    ts = load_trial_kinematics(
        DATA,
        xmalab_spec(pixel_convention={"origin": 1, "y_axis": "up", "distorted": False}),
        {"hip_l": "hipL"},
        settings=SETTINGS,
    )
    truth = read_xmalab_3d(DATA / "xmalab_points3d.csv").xyz[:, 0] * 1e-3
    assert np.nanmax(np.abs(ts["hip_l"] - truth)) > 1e-3
    assert np.nanmedian(ts["residual_hip_l"]) > 1e-4  # and the residual says so


@pytest.mark.external
def test_mayacam_calibrations_instead_of_dlt_coefficients(tmp_path):
    for camera in (1, 2):
        source = external_file(
            f"autoscoper-biplanar-calibration/xr_calib_left_knee_cam0{camera}.txt"
        )
        shutil.copy(
            source, tmp_path / f"cam{camera}.txt"
        )  # a temporary trial folder, not the repository
    shutil.copy(DATA / "xmalab_points2d_offsets.csv", tmp_path / "p.csv")
    spec = xmalab_spec(
        points_2d="p.csv",
        dlt_coefficients=None,
        camera_calibrations=["cam1.txt", "cam2.txt"],
        image_size_px=None,
    )
    ts = load_trial_kinematics(tmp_path, spec, {"hip_l": "hipL"}, settings=SETTINGS)
    # The sample files were made with the knee set-up's DLT (12 significant digits).
    np.testing.assert_allclose(
        ts["hip_l"], read_xmalab_3d(DATA / "xmalab_points3d.csv").xyz[:, 0] * 1e-3, atol=1e-9
    )


def synthetic_camera(yaw_deg: float) -> MayaCamCalibration:
    """A 640 x 512 x-ray camera 1 m from the origin, looking at it."""
    yaw = np.radians(yaw_deg)
    rotation = np.array(
        [[np.cos(yaw), 0.0, -np.sin(yaw)], [0.0, 1.0, 0.0], [np.sin(yaw), 0.0, np.cos(yaw)]]
    )
    K = np.array([[2000.0, 0.0, 330.0], [0.0, 2000.0, 250.0], [0.0, 0.0, 1.0]])
    return MayaCamCalibration((640, 512), K, rotation, np.array([0.0, 0.0, 1000.0]))


@pytest.fixture(scope="module")
def distorted_trial(tmp_path_factory):
    """Two cameras 90° apart, distorted landmarks, grid images with the same distortion, known 3-D truth."""
    import cv2

    folder = tmp_path_factory.mktemp("trial")
    (folder / "xray").mkdir()
    cameras = [synthetic_camera(0.0), synthetic_camera(90.0)]
    centres = [(320.0, 260.0), (310.0, 250.0)]
    k1 = 8e-7
    for c, camera in enumerate(cameras):
        write_mayacam(folder / "xray" / f"cam{c + 1}.txt", camera)
        ideal = ideal_grid_points(image_size_px=(640, 512), spacing_px=16.0, angle_deg=2.0 - 4 * c)
        image = render_grid_image(
            radial_distort(ideal, centre_px=centres[c], k1=k1), image_size_px=(640, 512), seed=c
        )
        cv2.imwrite(str(folder / "xray" / f"grid_cam{c + 1}.png"), image)
    t = np.arange(200) / 1000.0
    truth = np.stack(
        [
            np.stack(
                [
                    70 * np.sin(2 * np.pi * 3 * t),
                    50 * np.cos(2 * np.pi * 2 * t),
                    50 * np.sin(2 * np.pi * t),
                ],
                axis=1,
            ),
            np.stack([-30 + 60 * t, 10 * np.sin(2 * np.pi * 4 * t), -20 + 0 * t], axis=1),
        ],
        axis=1,
    )  # (200, 2, 3) mm
    xy = np.empty((200, 2, 2, 2))
    for c, camera in enumerate(cameras):
        dlt_px = project(dlt_from_mayacam(camera), truth.reshape(-1, 3))
        canonical = convert_pixels(
            dlt_px, source=DLT_CONVENTION, target=CANONICAL, image_height=512
        )
        xy[:, :, c] = radial_distort(canonical, centre_px=centres[c], k1=k1).reshape(200, 2, 2)
    xy[50:54, 0, 1] = np.nan  # a 4-frame gap in camera 2
    xy[100:130, 1, 0] = np.nan  # a 30-frame gap
    write_xmalab_2d(folder / "xray" / "points2d.csv", ["tob", "hipL"], xy)
    spec = {
        "format": "xmalab",
        "points_2d": "xray/points2d.csv",
        "camera_calibrations": ["xray/cam1.txt", "xray/cam2.txt"],
        "frame_rate_hz": 1000.0,
        "length_unit": "mm",
        "pixel_convention": {"origin": 0, "y_axis": "down", "distorted": True},
        "undistortion": {
            "grid_images": ["xray/grid_cam1.png", "xray/grid_cam2.png"],
            "grid_spacing_px": 16.0,
        },
    }
    return folder, spec, truth * 1e-3


def test_distorted_points_are_undistorted_then_reconstructed(distorted_trial):
    folder, spec, truth = distorted_trial
    ts = load_trial_kinematics(
        folder, spec, {"beak_tip": "tob", "hip_l": "hipL"}, settings=SETTINGS
    )
    error = np.linalg.norm(ts["beak_tip"] - truth[:, 0], axis=1)
    assert (
        np.nanmedian(error) < 3e-5 and np.nanmax(error) < 1e-4
    )  # < 0.1 mm (0.2 px) with up to 4 px of distortion
    assert ts["gap_filled_beak_tip"].sum() == 4 and ts.info["gaps"]["beak_tip"]["filled"] == [
        [51, 54]
    ]
    assert (
        ts.info["gaps"]["hip_l"]["unfilled"] == [[101, 130]]
        and np.isnan(ts["hip_l"][100:130]).all()
    )
    assert set(ts.info["undistortion"]) == {"camera 1", "camera 2"}
    assert ts.info["undistortion"]["camera 1"]["info"]["n_dots_matched"] > 400
    assert np.nanmedian(ts["residual_beak_tip"]) < 5e-5
    # Ignoring the distortion is millimetres off, and the residual grows:
    naive = dict(spec, pixel_convention={"origin": 0, "y_axis": "down", "distorted": False})
    wrong = load_trial_kinematics(folder, naive, {"beak_tip": "tob"}, settings=SETTINGS)
    assert np.nanmedian(
        np.linalg.norm(wrong["beak_tip"] - truth[:, 0], axis=1)
    ) > 10 * np.nanmedian(error)


def test_a_saved_model_is_reused_for_another_trial(distorted_trial, tmp_path):
    import json

    folder, spec, _ = distorted_trial
    first = load_trial_kinematics(folder, spec, {"beak_tip": "tob"}, settings=SETTINGS)
    files = []
    for c in (1, 2):
        path = tmp_path / f"model_cam{c}.json"
        path.write_text(json.dumps(first.info["undistortion"][f"camera {c}"]))
        files.append(str(path))
    reuse = dict(spec, undistortion={"model_file": files})
    again = load_trial_kinematics(folder, reuse, {"beak_tip": "tob"}, settings=SETTINGS)
    np.testing.assert_allclose(again["beak_tip"], first["beak_tip"], atol=1e-12, equal_nan=True)


def test_lab_frame_rotation_and_origin(distorted_trial):
    folder, spec, truth = distorted_trial
    rotation = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]
    ts = load_trial_kinematics(
        folder,
        dict(spec, lab_frame={"rotation": rotation, "origin_m": [1.0, 0.0, 0.0]}),
        {"beak_tip": "tob"},
        settings=SETTINGS,
    )
    expected = truth[:, 0] @ np.array(rotation).T + [1.0, 0.0, 0.0]
    assert np.nanmedian(np.linalg.norm(ts["beak_tip"] - expected, axis=1)) < 3e-5


def test_max_gap_setting_is_honoured(distorted_trial):
    folder, spec, _ = distorted_trial
    strict = SETTINGS.with_overrides({"kinematics": {"max_gap_frames": 3}})
    ts = load_trial_kinematics(folder, spec, {"beak_tip": "tob"}, settings=strict)
    assert not ts["gap_filled_beak_tip"].any() and ts.info["gaps"]["beak_tip"]["unfilled"] == [
        [51, 54]
    ]


def test_three_d_formats(tmp_path):
    trc = load_trial_kinematics(
        DATA,
        {"format": "trc", "points_3d": "markers.trc", "frame_rate_hz": 1000.0},
        {"hip_l": "hipL"},
        settings=SETTINGS,
    )
    np.testing.assert_allclose(trc["hip_l"][0], [0.0125, 0.03025, -0.0015])
    # 3 valid samples cannot carry a cubic spline: the 1-frame gap is reported, not filled.
    assert not trc["gap_filled_hip_l"].any() and trc.info["gaps"]["hip_l"]["too_few_samples"]
    assert trc.info["gaps"]["hip_l"]["unfilled"] == [[2, 2]]
    assert np.isnan(trc["residual_hip_l"]).all()
    simi = load_trial_kinematics(
        DATA,
        {
            "format": "simi",
            "points_3d": "simi_table.txt",
            "frame_rate_hz": 1000.0,
            "length_unit": "mm",
            "columns": {"hipL": ["hipL X", "hipL Y", "hipL Z"]},
            "table": {"decimal": ",", "skip_lines": 2, "frame_column": "Frame"},
        },
        {"hip_l": "hipL"},
        settings=SETTINGS,
    )
    np.testing.assert_allclose(simi["hip_l"][0], [0.0125, 0.03025, -0.0015])
    dltdv = load_trial_kinematics(
        DATA,
        {
            "format": "dltdv",
            "points_3d": "dltdv_xyzpts.csv",
            "residuals_3d": "dltdv_xyzres.csv",
            "frame_rate_hz": 100.0,
            "length_unit": "m",
        },
        {"beak_tip": "pt1"},
        settings=SETTINGS,
    )
    np.testing.assert_allclose(dltdv["beak_tip"][:2], [[1.5, 2.5, 3.5], [1.6, 2.6, 3.6]])
    np.testing.assert_allclose(dltdv.time, [0.0, 0.01, 0.02])
    assert dltdv.info["reconstruction"]["file_residual_median"]["pt1"] == pytest.approx(0.4)


def test_missing_frame_rows_become_gaps(tmp_path):
    (tmp_path / "p.csv").write_text(
        "Frame,a_X,a_Y,a_Z\n1,1,1,1\n2,2,2,2\n4,4,4,4\n5,5,5,5\n6,6,6,6\n"
    )
    ts = load_trial_kinematics(
        tmp_path,
        {"format": "xmalab3d", "points_3d": "p.csv", "frame_rate_hz": 100.0},
        {"a": "a"},
        settings=SETTINGS,
    )
    assert ts.info["frames"] == [1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose(ts["a"][2], [0.003] * 3)
    assert ts["gap_filled_a"].tolist() == [False, False, True, False, False, False]


def bad(spec_changes=None, landmarks=None, folder=DATA):
    spec = xmalab_spec(**(spec_changes or {}))
    return load_trial_kinematics(folder, spec, landmarks or {"hip_l": "hipL"}, settings=SETTINGS)


@pytest.mark.parametrize(
    ("changes", "landmarks", "message", "where"),
    [
        ({"format": "c3d", "points_2d": None}, None, "unknown format", "key 'kinematics.format'"),
        (
            {"pixel_convention": None},
            None,
            "does not record its pixel origin",
            "key 'kinematics.pixel_convention'",
        ),
        (
            {"pixel_convention": {"origin": 0, "y_axis": "down"}},
            None,
            "required for 2-D exports",
            "key 'kinematics.pixel_convention.distorted'",
        ),
        ({"image_size_px": None}, None, "image height is needed", "key 'kinematics.image_size_px'"),
        (
            {"image_size_px": [[H, H]]},
            None,
            "one entry per camera (2)",
            "key 'kinematics.image_size_px'",
        ),
        (
            {"dlt_coefficients": None},
            None,
            "need dlt_coefficients or camera_calibrations",
            "key 'kinematics.dlt_coefficients'",
        ),
        (
            {"points_2d": "../outside.csv"},
            None,
            "outside the trial folder",
            "key 'kinematics.points_2d'",
        ),
        (
            {"pixel_convention": {"origin": 0, "y_axis": "down", "distorted": True}},
            None,
            "need an undistortion",
            "key 'kinematics.undistortion'",
        ),
        (
            {"lab_frame": {"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}},
            None,
            "proper rotation",
            "key 'kinematics.lab_frame'",
        ),
        ({"points_2d": None}, None, "needs its 2-D points", "key 'kinematics.points_2d'"),
        ({"format": "dltdv", "points_2d": None}, None, "xypts", "key 'kinematics.points_2d'"),
        ({}, {"hip_l": "hipR"}, "marker 'hipR' is not in", "key 'landmarks.hip_l'"),
        ({}, {"trunk": ["tr1", 3]}, "marker name or a list", "key 'landmarks.trunk'"),
    ],
)
def test_bad_trial_json_sections_name_the_key(changes, landmarks, message, where):
    with pytest.raises(DataError) as error:
        bad(changes, landmarks)
    assert message in error.value.problem and error.value.where == where
    assert error.value.source.endswith("trial.json")


def test_missing_file_and_camera_count_mismatch(tmp_path):
    with pytest.raises(DataError, match="file not found"):
        bad({"points_2d": "absent.csv"})
    (tmp_path / "p.csv").write_text((DATA / "xmalab_points2d_offsets.csv").read_text())
    (tmp_path / "dlt.csv").write_text(
        "".join(
            line.split(",")[0] + "\n" for line in (DATA / "xmalab_dlt.csv").read_text().splitlines()
        )
    )
    with pytest.raises(DataError, match="1 camera"):
        bad({"points_2d": "p.csv", "dlt_coefficients": "dlt.csv"}, folder=tmp_path)


@pytest.mark.external
def test_real_one_camera_dltdv_export_is_refused_for_reconstruction(tmp_path):
    for kind in ("xypts", "offsets"):
        shutil.copy(
            external_file(f"lapsansky2022-dltdv8/LapsanskyArmstrong2022_data_{kind}.csv"),
            tmp_path / f"{kind}.csv",
        )
    spec = {
        "format": "dltdv",
        "points_2d": "xypts.csv",
        "offsets": "offsets.csv",
        "dlt_coefficients": "dlt.csv",
        "frame_rate_hz": 48.0,
    }
    with pytest.raises(DataError, match="needs at least 2"):
        load_trial_kinematics(tmp_path, spec, {"beak_tip": "pt1"}, settings=SETTINGS)


def test_trc_unit_and_rate_must_agree_with_trial_json():
    with pytest.raises(DataError, match="DataRate 1000"):
        load_trial_kinematics(
            DATA,
            {"format": "trc", "points_3d": "markers.trc", "frame_rate_hz": 500.0},
            {"a": "tob"},
            settings=SETTINGS,
        )
    with pytest.raises(DataError, match="is in 'mm'"):
        load_trial_kinematics(
            DATA,
            {
                "format": "trc",
                "points_3d": "markers.trc",
                "frame_rate_hz": 1000.0,
                "length_unit": "m",
            },
            {"a": "tob"},
            settings=SETTINGS,
        )


def test_resolve_landmarks_rejects_empty():
    with pytest.raises(DataError, match="must map landmark roles"):
        resolve_landmarks({})


def test_radial_undistortion_model_from_trial_json(distorted_trial):
    folder, spec, truth = distorted_trial
    radial = dict(spec, undistortion=dict(spec["undistortion"], model="radial"))
    ts = load_trial_kinematics(folder, radial, {"beak_tip": "tob"}, settings=SETTINGS)
    error = np.linalg.norm(ts["beak_tip"] - truth[:, 0], axis=1)
    assert np.nanmedian(error) < 5e-5
    assert ts.info["undistortion"]["camera 1"]["model"] == "radial"
