"""Scans read back: a chunk file changed since it was written is one line on a resume, and so is a dataset whose values changed."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.scan import load_scan, make_grid, resolve_evaluator, run_scan
from pipeline.scan.store import (
    ATTRIBUTES_DIGEST_ATTR,
    DIGEST_ATTR,
    chunk_path,
    variable_digest,
)


def _scan(tmp_path):
    grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(3, 3, 3))
    return grid, run_scan(
        grid,
        resolve_evaluator("admissible"),
        out=tmp_path / "a.nc",
        backend="serial",
        progress=False,
        chunk_points=9,
    )


@pytest.mark.parametrize("where", ["middle", "end"])
def test_a_chunk_file_with_a_flipped_byte_or_cut_short_is_named_on_resume(tmp_path, where):
    grid, first = _scan(tmp_path)
    path = chunk_path(first.scan_dir, 1)
    data = bytearray(path.read_bytes())
    if where == "middle":
        data[len(data) // 2] ^= 0x01  # inside an array's bytes: the zip member's CRC-32 fails
    else:
        del data[len(data) // 3 :]
    path.write_bytes(bytes(data))
    with pytest.raises(DataError, match=r"chunk_000001\.npz: .*unreadable chunk file"):
        run_scan(
            grid,
            resolve_evaluator("admissible"),
            out=tmp_path / "a.nc",
            backend="serial",
            progress=False,
            chunk_points=9,
        )


def flip_a_byte_of_a_value(path, name: str) -> None:
    """Change one byte inside the stored values of variable ``name`` (its first non-zero value)."""
    import h5py
    import numpy as np

    with h5py.File(path, "r") as handle:
        variable = handle[name]
        offset = variable.id.get_offset()  # contiguous storage: the values' first byte
        values = variable[...].ravel()
        index = int(np.flatnonzero(np.isfinite(values) & (values != 0))[0])
        offset += index * variable.dtype.itemsize
    with open(path, "r+b") as handle:
        handle.seek(offset)
        byte = handle.read(1)[0]
        handle.seek(offset)
        handle.write(bytes([byte ^ 0x04]))


def _toy_scan(tmp_path, name="toy.nc"):
    grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(3, 3, 3))
    run_scan(
        grid,
        resolve_evaluator("tests.scan.toy_evaluators:continuation"),
        out=tmp_path / name,
        backend="serial",
        progress=False,
        chunk_points=9,
    )
    return tmp_path / name


def test_every_variable_is_written_with_the_digest_of_its_values_and_read_back_checked(tmp_path):
    import h5py

    path = _toy_scan(tmp_path)
    ds = load_scan(path)  # numbers, integers, booleans and text: each checked, none differs
    with h5py.File(path, "r") as handle:
        written = {name: handle[name].attrs[DIGEST_ATTR] for name in ds.data_vars}
    assert set(written) == {"root", "iterations", "status", "flag", "policy_code"}
    assert written == {
        name: variable_digest(ds[name].values, ds[name].attrs) for name in ds.data_vars
    }
    # the digests describe the file: the dataset in memory does not carry them
    assert all(DIGEST_ATTR not in ds.variables[name].attrs for name in ds.variables)
    assert ATTRIBUTES_DIGEST_ATTR not in ds.attrs


@pytest.mark.parametrize("name", ["root", "iterations"])
def test_a_flipped_byte_in_a_variables_values_is_one_line_naming_the_file_and_variable(
    tmp_path, name
):
    path = _toy_scan(tmp_path)
    before = load_scan(path)[name].values
    flip_a_byte_of_a_value(path, name)
    with pytest.raises(DataError, match=rf"toy\.nc: variable '{name}': its values are not those"):
        load_scan(path)
    with pytest.raises(DataError, match=f"variable '{name}'"):
        load_scan(path, lazy=True, verify=[name]).close()
    lazy = load_scan(path, lazy=True)  # unchecked unless asked: it reads no values
    assert (lazy[name].values != before).sum() == 1
    lazy.close()


def test_the_digests_come_from_the_values_alone_whatever_the_chunking(tmp_path):
    import h5py

    grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(3, 3, 3))
    for name, chunk_points in (("a.nc", 9), ("b.nc", 27)):
        run_scan(grid, resolve_evaluator("admissible"), out=tmp_path / name,
                 backend="serial", progress=False, chunk_points=chunk_points)  # fmt: skip
    a, b = load_scan(tmp_path / "a.nc"), load_scan(tmp_path / "b.nc")
    assert a.drop_attrs().identical(b.drop_attrs())
    with h5py.File(tmp_path / "a.nc") as first, h5py.File(tmp_path / "b.nc") as second:
        assert {n: first[n].attrs[DIGEST_ATTR] for n in a.data_vars} == {
            n: second[n].attrs[DIGEST_ATTR] for n in b.data_vars
        }


def test_a_scan_written_without_digests_is_read_unchecked(tmp_path):
    import h5py

    path = _toy_scan(tmp_path)
    with h5py.File(path, "a") as handle:  # as groundrun wrote maps before the digests
        for name in ("root", "iterations", "status", "flag", "policy_code"):
            del handle[name].attrs[DIGEST_ATTR]
    flip_a_byte_of_a_value(path, "root")
    assert load_scan(path)["root"].notnull().all()


def test_text_of_any_length_empty_or_not_ascii_reads_back_matching_its_digest(tmp_path):
    import h5py

    grid = make_grid(k_hat=(2, 10), angle_deg=(45, 80), energy_hat=(1.5, 15), counts=(3, 3, 4))
    out = tmp_path / "labels.nc"
    run_scan(grid, resolve_evaluator("tests.scan.toy_evaluators:labels"), out=out,
             backend="serial", progress=False, chunk_points=5)  # fmt: skip
    ds = load_scan(out)
    assert {"", "ψ > 1.05, φ0"} <= set(ds["label"].values.ravel())
    with h5py.File(out, "r") as handle:
        assert handle["label"].attrs[DIGEST_ATTR] == variable_digest(
            ds["label"].values, ds["label"].attrs
        )
    # a value changed to another (as a flipped byte in the file's heap would) is seen
    changed = ds["label"].values.copy()
    changed.flat[0] = "ok" if changed.flat[0] != "ok" else ""
    assert variable_digest(changed) != variable_digest(ds["label"].values)
    assert variable_digest(changed.astype(object)) == variable_digest(changed)


@pytest.mark.parametrize(
    "values",
    [np.array(["", ""]), np.array([], dtype=str), np.zeros((0, 3)), np.array([True, False])],
    ids=["all-empty text", "no text", "no numbers", "booleans"],
)
def test_a_digest_is_made_of_any_variable_however_degenerate(values):
    digest = variable_digest(values)
    assert len(digest) == 64
    if values.dtype.kind == "U":
        assert variable_digest(values.astype(object)) == digest  # as xarray may read text back


def test_a_scan_with_any_bit_flipped_reads_the_same_or_is_one_data_error(tmp_path):
    # seeded single-bit flips anywhere in the file: HDF5's metadata checksums, its errors
    # and the values' digests between them leave no silently different dataset, no crash
    import random

    path = _toy_scan(tmp_path)
    reference = load_scan(path)
    data = path.read_bytes()
    damaged = tmp_path / "damaged.nc"
    rng = random.Random(20)
    outcomes = {"same": 0, "DataError": 0}
    for _ in range(200):
        flipped = bytearray(data)
        flipped[rng.randrange(len(flipped))] ^= 1 << rng.randrange(8)
        damaged.write_bytes(bytes(flipped))
        try:
            read = load_scan(damaged)
        except DataError as exc:
            assert "\n" not in str(exc) and str(damaged) in str(exc)
            outcomes["DataError"] += 1
        else:
            assert read.identical(reference)
            outcomes["same"] += 1
    assert outcomes["DataError"] > 0 and outcomes["same"] > 0
