"""Every reader, fed seeded corruptions of real files, ends in a DataError or a read — never another exception.

The cases (truncation, flipped bytes, inserted and deleted lines, numbers made text or
NaN) come from :mod:`tests.io.fuzzing`; ``benchmarks/fuzz_readers.py`` runs the same
with 10 000 cases per reader.
"""

from __future__ import annotations

import pytest

from tests.io.fuzzing import READERS, fuzz_reader, seed_files, write_synthetic_seeds

# C3D cases cost ~0.5 s each (ezc3d parses corrupted headers slowly): fewer here,
# the benchmark runs the full budget.
CASES = {name: 200 for name in READERS} | {"c3d": 40}


@pytest.mark.parametrize("name", sorted(READERS))
def test_corrupted_inputs_end_in_a_data_error_or_a_read(name, tmp_path):
    if not seed_files(name, write_synthetic_seeds(tmp_path / "synthetic")):
        pytest.skip(f"no input the {name} reader reads (external data missing)")
    report = fuzz_reader(name, CASES[name], tmp_path, seed=20)
    assert report.cases == CASES[name]
    assert report.crashes == []
    assert report.data_errors > 0  # the corruptions are seen, not silently read
