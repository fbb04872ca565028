"""``pipeline.maps.warmup`` and ``groundrun warmup``: every kernel group compiled or loaded, each said."""

from __future__ import annotations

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
