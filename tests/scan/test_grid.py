"""The scan grid: linspace axes, C-order points, worker-independent chunks, stable fingerprints."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.errors import DataError
from pipeline.scan.grid import chunks, grid_from_dict, make_grid


def paper_grid(n=24, policy="aperture"):
    return make_grid(
        k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=n, policy=policy
    )


def test_axes_are_linspace_with_both_ends():
    grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(5, 8, 24))
    coords = grid.coords()
    assert coords["k_hat"].tolist() == [2.0, 4.0, 6.0, 8.0, 10.0]
    assert (
        coords["phi0_deg"][0] == 45.0
        and coords["phi0_deg"][-1] == 80.0
        and coords["phi0_deg"].size == 8
    )
    np.testing.assert_array_equal(coords["energy_hat"], np.linspace(1.5, 15, 24))


def test_attack_policy_names_the_angle_axis_alpha0():
    assert paper_grid(3, "attack").dims == ("k_hat", "alpha0_deg", "energy_hat")
    assert paper_grid(3).dims == ("k_hat", "phi0_deg", "energy_hat")


def test_points_follow_c_order_with_angles_in_radians():
    grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(3, 4, 5))
    k, a, e = np.meshgrid(*grid.coords().values(), indexing="ij")
    expected = np.column_stack([k.ravel(), np.radians(a.ravel()), e.ravel()])
    np.testing.assert_allclose(grid.points(), expected, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(grid.points(7, 19), grid.points()[7:19])


@given(n_points=st.integers(1, 400), chunk_points=st.integers(1, 97))
@settings(max_examples=60, deadline=None)
def test_chunks_partition_the_points_in_order(n_points, chunk_points):
    # a 1 x 1 x n grid with distinct energy ends has n points
    grid = make_grid(
        k_hat=(4, 4),
        angle_deg=(60, 60),
        energy_hat=(1.5, 1.5 if n_points == 1 else 15),
        counts=(1, 1, n_points),
    )
    parts = chunks(grid, chunk_points)
    assert [c.index for c in parts] == list(range(len(parts)))
    covered = np.concatenate([np.arange(c.start, c.stop) for c in parts])
    np.testing.assert_array_equal(covered, np.arange(n_points))
    assert (
        all(c.n_points == chunk_points for c in parts[:-1])
        and 1 <= parts[-1].n_points <= chunk_points
    )


def test_fingerprint_is_sha256_of_canonical_json_and_changes_with_every_field():
    grid = paper_grid(24)
    canonical = json.dumps(grid.to_dict(), sort_keys=True, separators=(",", ":"))
    assert grid.fingerprint() == hashlib.sha256(canonical.encode()).hexdigest()
    variants = [
        paper_grid(25),
        paper_grid(24, "attack"),
        make_grid(k_hat=(2, 10.5), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=24),
        make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(24, 24, 23)),
    ]
    prints = {grid.fingerprint(), *(v.fingerprint() for v in variants)}
    assert len(prints) == 1 + len(variants)
    assert paper_grid(24).fingerprint() == grid.fingerprint()


@given(
    low=st.floats(0.1, 50),
    width=st.floats(0.01, 50),
    n=st.integers(2, 30),
    policy=st.sampled_from(["aperture", "attack"]),
)
@settings(max_examples=40, deadline=None)
def test_grid_round_trips_through_its_dict(low, width, n, policy):
    grid = make_grid(
        k_hat=(low, low + width),
        angle_deg=(10, 170),
        energy_hat=(low, low + 2 * width),
        counts=n,
        policy=policy,
    )
    again = grid_from_dict(json.loads(json.dumps(grid.to_dict())))
    assert again == grid and again.fingerprint() == grid.fingerprint()


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"k_hat": (10, 2)}, "k_hat"),
        ({"k_hat": (0, 2)}, "k_hat"),
        ({"angle_deg": (45, 190)}, "phi0_deg"),
        ({"energy_hat": (-1, 15)}, "energy_hat"),
        ({"counts": (24, 0, 24)}, "n_phi0_deg"),
        ({"counts": (1, 24, 24)}, "k_hat"),
        ({"policy": "angle"}, "policy"),
    ],
)
def test_bad_ranges_are_one_line_data_errors_naming_the_key(kwargs, key):
    base = {"k_hat": (2, 10), "angle_deg": (45, 80), "energy_hat": (1.5, 15), "counts": 24}
    with pytest.raises(DataError) as info:
        make_grid(**{**base, **kwargs}, source="cmd")
    message = str(info.value)
    assert "\n" not in message and message.startswith("cmd: ") and f"'{key}'" in message


def test_a_grid_larger_than_the_memory_is_refused_unless_forced():
    from pipeline.errors import UsageError
    from pipeline.scan.grid import check_scan_size, scan_memory_bytes

    grid = paper_grid(n=100)
    needed = scan_memory_bytes(grid, 45)
    assert needed == 100**3 * 45 * 16
    assert check_scan_size(grid, 45, memory_bytes=needed) == needed
    with pytest.raises(UsageError, match=r"100 x 100 x 100 grid is 1e\+06 points.*--force"):
        check_scan_size(grid, 45, memory_bytes=needed - 1)
    assert check_scan_size(grid, 45, memory_bytes=needed - 1, force=True) == needed
