"""The tutorial notebooks run top to bottom and their stored outputs are current.

Each notebook is executed (nbclient) on the bundled example trials as
``notebooks/_build_notebooks.py`` executes it, and every text output (stdout,
results' ``text/plain``) is compared with the one stored in the notebook; a figure
must be there in both. Numbers are compared to a relative 1e-6 so that the last
digits of a different BLAS do not count; the text around them must be identical.
"""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import pytest

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
ADDRESS = re.compile(r"0x[0-9a-fA-F]{6,}")


def _text_outputs(notebook) -> list[tuple[int, str, str]]:
    """(cell index, kind, text) of every output a reader sees as text, in order."""
    found = []
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type != "code":
            continue
        for output in cell.get("outputs", []):
            if output.output_type == "stream" and output.name == "stdout":
                found.append((index, "stdout", output.text))
            elif output.output_type in ("execute_result", "display_data"):
                data = output.get("data", {})
                found.append((index, "text/plain", data.get("text/plain", "")))
                if "image/png" in data:
                    found.append((index, "image/png", ""))
            elif output.output_type == "error":
                found.append((index, "error", f"{output.ename}: {output.evalue}"))
    return found


def _same_text(stored: str, fresh: str, *, rel: float = 1e-6) -> bool:
    stored, fresh = ADDRESS.sub("0x", stored), ADDRESS.sub("0x", fresh)
    if NUMBER.split(stored) != NUMBER.split(fresh):
        return False
    a, b = NUMBER.findall(stored), NUMBER.findall(fresh)
    return len(a) == len(b) and all(
        x == y or float(x) == pytest.approx(float(y), rel=rel, abs=1e-12) for x, y in zip(a, b)
    )


def test_text_comparison_ignores_last_digits_and_addresses_but_not_changes():
    assert _same_text("psi 1.6047687 at 0x7f8e12ab34", "psi 1.6047688 at 0x7f00aa0000")
    assert not _same_text("psi 1.6047687", "psi 1.6147687")
    assert not _same_text("100% inside", "83% inside")
    assert not _same_text("inside True", "inside False")


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs_top_to_bottom_and_its_stored_outputs_are_current(path, tmp_path):
    import sys

    sys.path.insert(0, str(NOTEBOOK_DIR))
    try:
        from _build_notebooks import execute
    finally:
        sys.path.remove(str(NOTEBOOK_DIR))

    stored = nbformat.read(path, as_version=4)
    fresh = nbformat.read(path, as_version=4)
    for cell in fresh.cells:
        if cell.cell_type == "code":
            cell.outputs = []
            if "parameters" in cell.metadata.get("tags", []):
                # the notebook's results folder, moved out of the source tree
                cell.source = re.sub(
                    r"^RESULTS = .*$",
                    f"RESULTS = Path({str(tmp_path / 'results')!r})",
                    cell.source,
                    flags=re.M,
                )
    execute(fresh, cwd=NOTEBOOK_DIR)
    before, after = _text_outputs(stored), _text_outputs(fresh)
    assert [o for o in after if o[1] == "error"] == []
    assert before, f"{path.name} is stored without outputs: run notebooks/_build_notebooks.py"
    assert [o[:2] for o in after] == [o[:2] for o in before], (
        f"{path.name}: the outputs changed shape; run notebooks/_build_notebooks.py"
    )
    stale = [
        (index, kind) for (index, kind, a), (_, _, b) in zip(before, after) if not _same_text(a, b)
    ]
    assert stale == [], (
        f"{path.name}: stale outputs in cells {stale}; run notebooks/_build_notebooks.py"
    )


def test_notebooks_read_groundruns_outputs_back_through_the_schema_checked_readers():
    # pd.read_csv of a steps.csv cut mid-row gives fewer rows without a word;
    # read_output_table / read_series refuse it, naming the file and the line
    plain = re.compile(r"\bpd\.read_(csv|parquet)\(")
    found = [
        (path.name, index)
        for path in NOTEBOOKS
        for index, cell in enumerate(nbformat.read(path, as_version=4).cells)
        if cell.cell_type == "code" and plain.search(cell.source)
    ]
    assert found == []
