"""Benchmark of the kinematics ingest: read and reconstruct 16 landmarks × 2 cameras × 2 s at 1 kHz.

Target: <= 100 ms median for ``load_trial_kinematics`` on an XMALab 2-D export (2000 frames,
16 markers, 2 cameras, 2-D points with a few gaps) with a DLT coefficient file, imports and the grid
fit excluded. Two variants are timed side by side in one run:

- ``undistorted``: points exported undistorted (the common XMALab case);
- ``distorted``: points distorted, with a previously fitted undistortion model reused from a JSON
  file (``undistortion.model_file``), so the grid fit is excluded but the undistortion is timed.

The synthetic trial is written to a temporary folder first (not timed). Wall-clock and CPU
(process) medians are both printed: on a loaded machine the CPU time is the steadier figure. Run from
the repository root::

    .venv/bin/python benchmarks/bench_kinematics.py [--repeats 15]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _machine import processor_name

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

N_FRAMES, N_MARKERS, RATE = 2000, 16, 1000.0


def write_trial(folder: Path) -> tuple[dict, dict, dict]:
    """Two 640 x 512 cameras 90° apart; 16 moving markers; grid fitted once (not timed)."""
    from pipeline.io.mayacam import MayaCamCalibration
    from pipeline.physics.xray.dlt import (
        CANONICAL,
        DLT_CONVENTION,
        convert_pixels,
        dlt_from_mayacam,
        project,
    )
    from pipeline.physics.xray.grid_image import (
        ideal_grid_points,
        radial_distort,
        render_grid_image,
    )
    from pipeline.physics.xray.undistort import fit_undistortion, save_undistortion_model

    rng = np.random.default_rng(0)
    cameras = []
    for yaw in (0.0, np.pi / 2):
        rotation = np.array(
            [[np.cos(yaw), 0, -np.sin(yaw)], [0, 1, 0], [np.sin(yaw), 0, np.cos(yaw)]]
        )
        K = np.array([[2000.0, 0, 330.0], [0, 2000.0, 250.0], [0, 0, 1]])
        cameras.append(MayaCamCalibration((640, 512), K, rotation, np.array([0.0, 0.0, 1000.0])))
    coefficients = np.stack([dlt_from_mayacam(c) for c in cameras])
    t = np.arange(N_FRAMES) / RATE
    phase = rng.uniform(0, 2 * np.pi, (N_MARKERS, 3))
    amplitude = rng.uniform(10, 60, (N_MARKERS, 3))
    xyz = amplitude * np.sin(2 * np.pi * 2.0 * t[:, None, None] + phase)  # (n, m, 3) mm
    centre = (319.5, 255.5)
    k1 = 8e-7
    xy = {
        "undistorted": np.empty((N_FRAMES, N_MARKERS, 2, 2)),
        "distorted": np.empty((N_FRAMES, N_MARKERS, 2, 2)),
    }
    for c in range(2):
        dlt_px = project(coefficients[c], xyz.reshape(-1, 3))
        canonical = convert_pixels(
            dlt_px, source=DLT_CONVENTION, target=CANONICAL, image_height=512
        )
        xy["undistorted"][:, :, c] = canonical.reshape(N_FRAMES, N_MARKERS, 2)
        xy["distorted"][:, :, c] = radial_distort(canonical, centre_px=centre, k1=k1).reshape(
            N_FRAMES, N_MARKERS, 2
        )
    gaps = rng.integers(0, N_FRAMES - 10, 40)
    for g, marker in zip(gaps, rng.integers(0, N_MARKERS, 40)):
        for variant in xy.values():
            variant[g : g + 5, marker, 0] = np.nan
    markers = [f"m{i:02d}" for i in range(N_MARKERS)]
    header = ",".join(f"{m}_cam{c + 1}_{a}" for m in markers for c in range(2) for a in "XY")
    for name, values in xy.items():
        rows = [
            ",".join("NaN" if np.isnan(v) else f"{v:.12g}" for v in values[f].ravel())
            for f in range(N_FRAMES)
        ]
        (folder / f"points2d_{name}.csv").write_text(header + "\n" + "\n".join(rows) + "\n")
    (folder / "dlt.csv").write_text(
        "\n".join(",".join(f"{coefficients[c, r]:.12g}" for c in range(2)) for r in range(11))
        + "\n"
    )
    grid = render_grid_image(
        radial_distort(
            ideal_grid_points(image_size_px=(640, 512), spacing_px=16.0), centre_px=centre, k1=k1
        ),
        image_size_px=(640, 512),
    )
    model = fit_undistortion(grid, spacing_px=16.0)
    save_undistortion_model(model, folder / "model.json")
    base = {
        "format": "xmalab",
        "dlt_coefficients": "dlt.csv",
        "frame_rate_hz": RATE,
        "length_unit": "mm",
        "image_size_px": [[640, 512], [640, 512]],
    }
    specs = {
        "undistorted": dict(
            base,
            points_2d="points2d_undistorted.csv",
            pixel_convention={"origin": 0, "y_axis": "down", "distorted": False},
        ),
        "distorted": dict(
            base,
            points_2d="points2d_distorted.csv",
            pixel_convention={"origin": 0, "y_axis": "down", "distorted": True},
            undistortion={"model_file": ["model.json", "model.json"]},
        ),
    }
    return specs, {f"role_{i:02d}": m for i, m in enumerate(markers)}, {"xyz_mm": xyz}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    from pipeline.settings import load_settings
    from pipeline.workflow.kinematics import load_trial_kinematics

    settings = load_settings()
    print(
        f"processor: {processor_name()}; python {platform.python_version()}; numpy {np.__version__}"
    )
    print(
        f"{N_MARKERS} landmarks x 2 cameras x {N_FRAMES} frames ({N_FRAMES / RATE:g} s at {RATE:g} Hz)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        specs, landmarks, truth = write_trial(folder)
        times: dict[str, list[float]] = {name: [] for name in specs}
        cpu_times: dict[str, list[float]] = {name: [] for name in specs}
        errors = {}
        for (
            name,
            spec,
        ) in specs.items():  # warm-up: file cache, lazy imports, the model's lookup table
            ts = load_trial_kinematics(folder, spec, landmarks, settings=settings)
            stacked = np.stack([ts[f"role_{i:02d}"] for i in range(N_MARKERS)], axis=1)
            error = np.linalg.norm(stacked - truth["xyz_mm"] * 1e-3, axis=-1)
            errors[name] = (float(np.nanmedian(error)), float(np.nanmax(error)))
        for _ in range(args.repeats):
            for name, spec in specs.items():  # interleaved, side by side
                start, cpu = time.perf_counter(), time.process_time()
                load_trial_kinematics(folder, spec, landmarks, settings=settings)
                times[name].append(time.perf_counter() - start)
                cpu_times[name].append(time.process_time() - cpu)
        for name in specs:
            median = statistics.median(times[name]) * 1e3
            print(
                f"{name:12s} median {median:7.1f} ms wall, {statistics.median(cpu_times[name]) * 1e3:.1f} ms CPU "
                f"(wall min {min(times[name]) * 1e3:.1f}, max {max(times[name]) * 1e3:.1f}; "
                f"{args.repeats} runs)  target <= 100 ms: {'ok' if median <= 100 else 'MISSED'}; "
                f"3-D error median {errors[name][0] * 1e6:.1f} µm, max {errors[name][1] * 1e6:.1f} µm"
            )
        ratio = statistics.median(times["distorted"]) / statistics.median(times["undistorted"])
        print(f"distorted / undistorted: {ratio:.2f}")
        print(json.dumps({name: statistics.median(v) for name, v in times.items()}))


if __name__ == "__main__":
    main()
