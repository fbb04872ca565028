"""Write the tutorial notebooks (run once after editing; outputs are not stored).

Usage: .venv/bin/python notebooks/_build_notebooks.py
"""

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent


def write(name, cells):
    notebook = new_notebook(cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3"}})
    nbformat.write(notebook, HERE / name)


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
        "from pipeline import overlay"
    ),
    new_markdown_cell("## One fixed point, computed by the compiled path and by the scipy reference path"),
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

write("03_solver.ipynb", SOLVER)
