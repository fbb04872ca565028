"""``pipeline.maps.warmup`` and ``groundrun warmup``: every kernel group compiled or loaded, each said."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from pipeline import cli
from pipeline.maps import periodic
from pipeline.maps.search import search_chunk_nb
from pipeline.maps.warmup import KERNELS, warm_up


def test_warm_up_reports_each_kernel_group_and_leaves_the_search_compiled():
    lines = []
    seconds = warm_up(lines.append)
    assert list(seconds) == [name for name, _ in KERNELS]
    assert all(value >= 0.0 for value in seconds.values())
    for name, _ in KERNELS:
        assert any(line.startswith(f"{name}: ready in ") for line in lines)
    # the search kernel is in memory now, so the overlay would not announce a compilation
    assert search_chunk_nb.signatures and periodic.search_is_compiled()


def test_warmup_command_prints_progress_and_exits_zero(capsys):
    assert cli.main(["warmup"]) == 0
    err = capsys.readouterr().err
    assert "groundrun warmup: search:" in err and "done in" in err
    assert cli.main(["warmup", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


# runs in a fresh process with an empty numba cache, so that every kernel is compiled (a kernel
# loaded from the cache does not compile its callees): prints each solver kernel's signatures
_LIST_SPECIALISATIONS = r"""
import gc, json
from numba.core.registry import CPUDispatcher
from pipeline.maps.warmup import warm_up
warm_up()
found = {}
for obj in gc.get_objects():
    if isinstance(obj, CPUDispatcher) and obj.py_func.__module__.startswith("pipeline."):
        name = f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"
        found[name] = [str(sig) for sig in obj.signatures]
print(json.dumps(found))
"""


@pytest.mark.slow
def test_cold_warm_up_compiles_each_solver_kernel_once(tmp_path):
    # a constant argument at a call site inside compiled code is typed as a literal, and numba
    # compiles the callee again for each literal value: the solver's kernels are written so
    # that each compiles once (the first cold run's wait grows with every specialisation)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    done = subprocess.run(
        [sys.executable, "-c", _LIST_SPECIALISATIONS],
        capture_output=True, text=True, env=env, check=True,
    )  # fmt: skip
    found = json.loads(done.stdout.strip().splitlines()[-1])
    assert "pipeline.maps.search.search_chunk_nb" in found
    assert "pipeline.bslip.fast.integrate_phase" in found
    repeated = {name: sigs for name, sigs in found.items() if len(sigs) > 1}
    assert repeated == {}
    literal = {name: sigs for name, sigs in found.items() if "Literal" in " ".join(sigs)}
    assert literal == {}
