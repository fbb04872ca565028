"""The scan directory read back on a resume: a chunk file changed since it was written is one line."""

from __future__ import annotations

import pytest

from pipeline.errors import DataError
from pipeline.scan import make_grid, resolve_evaluator, run_scan
from pipeline.scan.store import chunk_path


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
