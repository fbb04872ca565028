"""A tiny hand-built map dataset (2 x 2 x 2) shared by the summary and plot tests."""

from __future__ import annotations

import numpy as np
import pytest


def hand_map(angle_name="phi0_deg", angles=(50.0, 60.0), exists_at=((0, 0, 1), (0, 1, 1), (1, 0, 0), (1, 1, 1))):  # fmt: skip
    import xarray as xr

    shape = (2, 2, 2)
    exists = np.zeros(shape, dtype=bool)
    for idx in exists_at:
        exists[idx] = True
    fill = {
        "psi": [1.1, 1.5, 1.7, 1.2],
        "gr": [1.0, 2.0, 3.0, 4.0],
        "abs_lambda": [1.0, 1.1, 1.5, 1.2],
        "td_angle_deg": [48.0, 52.0, 55.0, 61.0],
        "attack_abs_lambda": [20.0, 30.0, 10.0, 0.9],
    }
    stab = ["unstable_spiral", "unstable_spiral", "saddle", "unstable_spiral"]
    attack_stab = ["saddle", "saddle", "unstable_spiral", "stable_node"]
    data = {}
    for name, values in fill.items():
        arr = np.full(shape, np.nan)
        for idx, v in zip(exists_at, values):
            arr[idx] = v
        data[name] = arr
    for name, values in (("stability", stab), ("attack_stability", attack_stab)):
        arr = np.full(shape, "", dtype=object)
        for idx, v in zip(exists_at, values):
            arr[idx] = v
        data[name] = arr.astype(str)
    paper = exists.copy()
    if len(exists_at) > 1:
        paper[exists_at[1]] = False
    multiple = np.zeros(shape, dtype=bool)
    multiple[exists_at[0]] = True
    dims = ("k_hat", angle_name, "energy_hat")
    ds = xr.Dataset(
        {
            "exists": (dims, exists),
            "found_by_exhaustive": (dims, exists.copy()),
            "found_by_paper": (dims, paper),
            "multiple_fixed_points": (dims, multiple),
            "newton_asymmetric": (dims, np.zeros(shape, dtype=bool)),
            "newton_extra": (dims, np.zeros(shape, dtype=bool)),
            **{name: (dims, values) for name, values in data.items()},
        },
        coords={"k_hat": [2.0, 4.0], angle_name: list(angles), "energy_hat": [5.0, 10.0]},
    )
    return ds


@pytest.fixture
def tiny_map():
    return hand_map()


@pytest.fixture
def tiny_attack_map():
    return hand_map("alpha0_deg", (40.0, 70.0), exists_at=((1, 1, 1),))
