"""Write the tutorial notebooks and store their outputs (run after editing a notebook here).

Usage: .venv/bin/python notebooks/_build_notebooks.py [NAME ...]

Each notebook is executed top to bottom from this folder, as a reader would run it,
and stored with its outputs so that it reads on a code host without running.
The stored outputs are deterministic: every random draw is seeded, cells carry no
timing metadata, cell ids are their positions, and stderr (warnings, first-run compile notices) is not stored.
tests/test_notebooks.py re-executes them and compares the outputs with these.
"""

import os
import sys
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent


def execute(notebook, *, cwd=HERE, timeout=600):
    """Run a notebook in a fresh kernel from ``cwd``; returns it with its outputs, cleaned."""
    from nbclient import NotebookClient

    client = NotebookClient(
        notebook,
        timeout=timeout,
        kernel_name="python3",
        record_timing=False,
        resources={"metadata": {"path": str(cwd)}},
    )
    # figures inline as PNG, as in JupyterLab (an MPLBACKEND=Agg set for tests would hide them)
    env = {**os.environ, "MPLBACKEND": "module://matplotlib_inline.backend_inline"}
    client.execute(env=env)
    return clean_outputs(notebook)


def clean_outputs(notebook):
    """Drop what differs from run to run: stderr streams and per-cell execution metadata."""
    for cell in notebook.cells:
        if cell.cell_type != "code":
            continue
        cell.metadata.pop("execution", None)
        cell.outputs = [
            o for o in cell.outputs if not (o.output_type == "stream" and o.name == "stderr")
        ]
    notebook.metadata.pop("widgets", None)
    return notebook


def write(name, cells, wanted=()):
    for index, cell in enumerate(cells):
        cell["id"] = f"cell-{index:02d}"  # nbformat draws random ids: keep diffs quiet
    notebook = new_notebook(
        cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3"}}
    )
    if wanted and name not in wanted:
        return
    nbformat.write(execute(notebook), HERE / name)
    print(f"wrote {name} with its outputs")



SOLVER = [
    new_markdown_cell(
        "# The BSLIP solver: a fixed point, its trajectory and GRF, a map slice\n\n"
        "The dimensionless bipedal spring-loaded inverted pendulum of Andrada et al. (2013), "
        "section 2.2: units T = 1/ω0, L = g/ω0², rest length l̂0 = k̂. Conventions, tolerances and "
        "statuses: `docs/bslip.md`."
    ),
    new_code_cell(
        "import numpy as np\n"
        "import matplotlib.pyplot as plt\n"
        "from pipeline.bslip import GRAVITY_M_S2, BirdScale, fixed_point, simulate_fixed_point\n"
        "from pipeline.workflow import overlay"
    ),
    new_markdown_cell(
        "## One fixed point, computed by the compiled path and by the scipy reference path"
    ),
    new_code_cell(
        "fast = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, path='fast')\n"
        "ref = fixed_point(5.3, energy_hat=10.0, phi0_deg=65.0, path='reference')\n"
        "for r in (fast, ref):\n"
        "    print(f'{r.path:9s} status={r.status} y*={r.y_hat:.10f} psi={r.psi:.6f} GR={r.gr:.6f} '\n"
        "          f'|lambda|={r.abs_lambda:.5f} {r.stability}')\n"
        "assert abs(fast.y_hat - ref.y_hat) < 1e-8"
    ),
    new_markdown_cell("## Its trajectory and leg forces over two steps"),
    new_code_cell(
        "traj = simulate_fixed_point(fast, n_steps=2)\n"
        "fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))\n"
        "ax1.plot(traj.state[:, 0], traj.state[:, 1])\n"
        "ax1.set_xlabel('x̂'); ax1.set_ylabel('ŷ'); ax1.set_title('CoM path (dimensionless)')\n"
        "for leg in range(2):\n"
        "    ax2.plot(traj.t, traj.force[:, leg, 1], label=f'leg {leg} vertical')\n"
        "    ax2.plot(traj.t, traj.force[:, leg, 0], '--', label=f'leg {leg} fore-aft')\n"
        "ax2.set_xlabel('t̂'); ax2.set_ylabel('force (body weights)'); ax2.legend(fontsize=7)\n"
        "ax2.set_title('Ground reaction forces')\n"
        "plt.tight_layout()"
    ),
    new_markdown_cell("## The same gait for a 0.2 kg quail running at 0.6 m/s"),
    new_code_cell(
        "# GR = v·ω0/g fixes the natural frequency for a given speed\n"
        "scale = BirdScale(mass_kg=0.2, omega0_rad_s=fast.gr * GRAVITY_M_S2 / 0.6)\n"
        "print(scale)\n"
        "si = traj.to_si(scale)\n"
        "print(f'step period {si.t[-1] - si.t[0]:.3f} s, peak vertical GRF {si.force[:, :, 1].sum(axis=1).max():.2f} N')"
    ),
    new_markdown_cell(
        "## A slice of the periodic domain at fixed GR\n\n"
        "Where does the fixed-aperture BSLIP run periodically at GR = 1.5? ψ of the solution, NaN where "
        "there is none (a coarse grid to keep the notebook quick; `groundrun map` scans the full space)."
    ),
    new_code_cell(
        "sl = overlay.map_slice_at_gr(1.5, k_hat=np.linspace(3, 8, 11), phi0_deg=np.linspace(50, 75, 11))\n"
        "plt.imshow(sl.psi, origin='lower', aspect='auto', extent=[50, 75, 3, 8])\n"
        "plt.colorbar(label='ψ'); plt.xlabel('φ0 (°)'); plt.ylabel('k̂'); plt.title('periodic solutions at GR = 1.5')\n"
        "print(f'{sl.periodic.mean():.0%} of the slice is periodic')"
    ),
]

ONE_TRIAL = [
    new_markdown_cell(
        "# One trial, stage by stage\n\n"
        "The experimental method of Andrada et al. (2013), sections 2.1 and 2.1.4, on one bundled "
        "example trial (a synthetic quail written in the lab's formats by `groundrun synth`; its "
        "`truth.json` holds the values a perfect pipeline recovers). Each cell runs one stage and plots it."
    ),
    new_code_cell(
        "from pathlib import Path\n"
        "import json\n"
        "import numpy as np\n"
        "import matplotlib.pyplot as plt\n"
        "from pipeline.settings import load_settings\n"
        "from pipeline.trial import load_trial, find_trials\n"
        "from pipeline.workflow.forces import load_trial_forces\n"
        "from pipeline.workflow.kinematics import load_trial_kinematics\n"
        "from pipeline.workflow.load import synchronize_trial\n"
        "from pipeline.physics.filter import filter_timeseries\n"
        "from pipeline.method import events\n"
        "from pipeline.workflow.process import process_trial\n"
        "settings = load_settings()\n"
        "trial_dir = find_trials(Path('..') / 'examples' / 'trials')[0]\n"
        "trial = load_trial(trial_dir)\n"
        "print(trial.trial_id, trial.animal_id, trial.body_mass_kg, 'kg')"
    ),
    new_markdown_cell(
        "## Ingest: force plates (volts → forces with each plate's 6 × 6 calibration) and x-ray landmarks (DLT)"
    ),
    new_code_cell(
        "plates = load_trial_forces(trial, settings)\n"
        "for plate in plates:\n"
        "    plt.plot(plate.time, plate['force'][:, 1], label=f\"plate {plate.info['plate']} Fz\")\n"
        "plt.xlabel('force clock (s)'); plt.ylabel('vertical force (N)'); plt.legend(); plt.title('calibrated plate forces')"
    ),
    new_code_cell(
        "kinematics = load_trial_kinematics(trial.trial_dir, trial.kinematics, trial.landmarks, settings=settings)\n"
        "for role in ('hip_l', 'toe_tip_l', 'toe_tip_r', 'beak_tip'):\n"
        "    if role in kinematics:\n"
        "        plt.plot(kinematics[role][:, 0] * 1e3, kinematics[role][:, 1] * 1e3, label=role)\n"
        "plt.axis('equal'); plt.xlabel('x (mm)'); plt.ylabel('y (mm)'); plt.legend(); plt.title('reconstructed landmarks, sagittal plane')\n"
        "print('max reconstruction residual (mm):', max(np.nanmax(kinematics[c]) for c in kinematics.channels if c.startswith('residual_')) * 1e3)"
    ),
    new_markdown_cell(
        "## Synchronize (trigger) and filter (zero-lag Butterworth, cutoff corrected for the double pass)"
    ),
    new_code_cell(
        "synced = synchronize_trial(trial, kinematics, plates, settings)\n"
        "print(f'force offset {synced.force_offset_s * 1e3:.1f} ms, method {synced.method}, resampling {synced.resampling}')\n"
        "raw = synced.forces[0]\n"
        "filtered = filter_timeseries(raw, cutoff_hz=settings['filter']['force_cutoff_hz'], order=settings['filter']['order'], channels=['force'], label='force')\n"
        "plt.plot(raw.time, raw['force'][:, 1], lw=0.5, label='raw')\n"
        "plt.plot(filtered.time, filtered['force'][:, 1], label='filtered')\n"
        "plt.legend(); plt.xlabel('time (s)'); plt.ylabel('Fz plate 1 (N)')\n"
        "print(filtered.info['filter'])"
    ),
    new_markdown_cell(
        "## Events: touch-down and take-off from the vertical force (threshold with hysteresis)"
    ),
    new_code_cell(
        "e = settings['events']\n"
        "for i, plate in enumerate(synced.forces):\n"
        "    found = events.plate_contacts(plate.time, plate['force'][:, 1], force_threshold_n=e['force_threshold_n'],\n"
        "                                  hysteresis_n=e['hysteresis_n'], min_contact_s=e['min_contact_s'], plate=i + 1)\n"
        "    print([(round(c.touchdown_s, 4), round(c.takeoff_s, 4)) for c in found])"
    ),
    new_markdown_cell(
        "## Centre of mass, virtual legs, parameters and the trial criteria\n\n"
        "`process_trial` runs the remaining stages; its per-sample series and tables are what "
        "`groundrun process` writes."
    ),
    new_code_cell(
        "result = process_trial(trial_dir, settings=settings)\n"
        "series = result.series\n"
        "fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.5))\n"
        "a.plot(series.time_s, series.com_kinematic_y_m * 1e3, label='kinematic')\n"
        "a.plot(series.time_s, series.com_fused_y_m * 1e3, label='fused (GRF double integration, fitted v0)')\n"
        "a.set_xlabel('time (s)'); a.set_ylabel('CoM height (mm)'); a.legend(fontsize=7)\n"
        "for step in result.steps:\n"
        "    inside = (series.time_s >= step['touchdown_s']) & (series.time_s <= step['takeoff_s'])\n"
        "    p = step['plate']\n"
        "    b.plot(series[f'leg_length_p{p}_m'][inside] * 1e3, np.hypot(series[f'force_p{p}_x_n'], series[f'force_p{p}_y_n'])[inside],\n"
        "           label=f\"step {step['step']}: k̂ = {step['k_hat']:.2f}\")\n"
        "b.set_xlabel('virtual leg length (mm)'); b.set_ylabel('|GRF| (N)'); b.legend(fontsize=7); plt.tight_layout()"
    ),
    new_code_cell(
        "truth = json.loads((trial_dir / 'truth.json').read_text())\n"
        "for step, true in zip(result.steps, truth['stances']):\n"
        "    print(f\"step {step['step']}: k̂ {step['k_hat']:.3f} (truth {true['k_hat']:.3f}), ψ {step['psi']:.3f} (truth {true['psi']:.3f}), \"\n"
        "          f\"GR {step['gr']:.3f} (truth {true['gr']:.3f})\")\n"
        "print('criteria:', [(c.name, round(c.value, 3), c.threshold, c.passed) for c in result.criteria])"
    ),
]

RESULTS = [
    new_markdown_cell(
        "# Statistics and the overlay from a results folder\n\n"
        "Runs the main job on the bundled example trials, then reads the results as an analyst "
        "would: the paper's Table 1 and Table 2 (with mixed models) and the birds' points on the "
        "periodic-solution map (Fig. 4B). The first cell says where the trials are and where the "
        "results go: a folder `example_results/` beside this notebook (change both for your own data; "
        "the results folder must not be inside a trial folder)."
    ),
    new_code_cell(
        "from pathlib import Path\n"
        "TRIALS = Path('..') / 'examples' / 'trials'\n"
        "RESULTS = Path('example_results')  # beside this notebook",
        metadata={"tags": ["parameters"]},
    ),
    new_code_cell(
        "from pipeline.settings import load_settings\n"
        "from pipeline.workflow.run import run_batch\n"
        "from pipeline.workflow.outputs import read_output_table\n"
        "from pipeline.workflow import stats\n"
        "result = run_batch(TRIALS, RESULTS, settings=load_settings(), check_figures=False, backend='serial', progress=False)\n"
        "sorted(p.name for p in RESULTS.iterdir())"
    ),
    new_markdown_cell(
        "The tables are read back as `groundrun stats` reads them: `read_output_table` checks each "
        "against its schema in `data_schemas/`, so a table cut short, a missing column or a value "
        "of the wrong type is an error naming the file and the line, never fewer rows or a wrong number."
    ),
    new_code_cell(
        "steps = read_output_table(RESULTS / 'steps.csv'); trials = read_output_table(RESULTS / 'trials.csv')\n"
        "trials[['trial_id', 'animal_id', 'alpha0_deg', 'phi0_deg', 'phi_leg0_deg', 'k_hat_mean', 'gr_mean', 'accepted', 'reject_reasons']]"
    ),
    new_markdown_cell(
        "## Table 1\n\n"
        "`correlation_matrix` is the numbers (Pearson's r); `correlations` the long table with "
        "p-values and cluster-bootstrap intervals; `table1` the printed layout with the paper's marks."
    ),
    new_code_cell(
        "statistics = result.statistics  # or stats.compute_statistics(steps, trials)\n"
        "statistics.correlation_matrix.round(3)"
    ),
    new_code_cell("statistics.table1"),
    new_markdown_cell("## Table 2: OLS beside the mixed models (animal as random intercept)"),
    new_code_cell("statistics.table2"),
    new_markdown_cell("## The overlay: which birds run where the BSLIP has a periodic solution"),
    new_code_cell(
        "overlay = read_output_table(RESULTS / 'overlay.csv')\n"
        'print(f"{overlay.inside.mean():.0%} of accepted trials inside the periodic domain")\n'
        "overlay[['trial_id', 'animal_id', 'k_hat', 'phi0_deg', 'gr', 'inside', 'psi_measured', 'psi_model', 'margin_nearest_edge']]"
    ),
    new_code_cell(
        "from IPython.display import Image\nImage(filename=str(RESULTS / 'figures' / 'overlay.png'))"
    ),
]

if __name__ == "__main__":  # tests import execute() from here without writing anything
    wanted = set(sys.argv[1:])
    write("01_one_trial.ipynb", ONE_TRIAL, wanted)
    write("02_statistics_and_overlay.ipynb", RESULTS, wanted)
    write("03_solver.ipynb", SOLVER, wanted)
