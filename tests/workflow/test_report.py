"""The report page's HTML without a browser: its sections, problems, counts and escaping."""

from __future__ import annotations

import io
import json
from html.parser import HTMLParser
from pathlib import Path, PurePath

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from pipeline.errors import DataError
from pipeline.fileio import write_csv_atomic, write_json_atomic
from pipeline.settings import default_settings, load_settings
from pipeline.workflow import report
from pipeline.workflow.outputs import FAILED_COLUMNS, STEP_COLUMNS, TRIAL_COLUMNS
from pipeline.workflow.run import build_manifest
from tests.workflow.written_tables import as_written

SECTION_ORDER = ["run", "problems", "trials", "each-trial", "statistics", "figures"]
NASTY_ERROR = 'force/plates.lvm: line 3: "<script>alert(1)</script>" & more'


def _trial_row(trial_id, *, accepted=True, phase_shift=10.0, **extra):
    row = {c: np.nan for c in TRIAL_COLUMNS}
    row.update(
        trial_id=trial_id,
        animal_id="A<1>",
        n_steps=2,
        accepted=accepted,
        reject_reasons="" if accepted else f"phase_shift: {phase_shift:.4g} deg > 45 deg",
        warnings="",
        diagnostic_warnings="",
        k_hat_mean=5.0,
        psi_mean=1.3,
        gr_mean=1.7,
        alpha0_deg=50.0,
        phi0_deg=66.0,
        cop_outside_m=0.0,
        cop_margin_m=0.0,
        speed_difference=0.01,
        max_speed_difference=0.05,
        aerial_s=0.0,
        max_aerial_s=0.0,
        phase_shift_deg=phase_shift,
        max_phase_shift_deg=45.0,
    )
    row.update(extra)
    return row


def _step_rows(trial_id):
    rows = []
    for step in (1, 2):
        row = {c: np.nan for c in STEP_COLUMNS}
        row.update(trial_id=trial_id, animal_id="A", step=step, plate=step, leg="left")
        row.update(k_hat=5.0 + step, psi=1.3, gr=1.7, status="ok", touchdown_check_ok=True)
        rows.append(row)
    return rows


@pytest.fixture
def mixed():
    """Three processed trials (accepted, rejected, warned) and one failed, in memory."""
    trials = pd.DataFrame(
        [
            _trial_row("T<&>1", k_hat_mean=4.0),
            _trial_row("T2", accepted=False, phase_shift=61.5, k_hat_mean=6.0),
            _trial_row(
                "T3",
                k_hat_mean=5.0,
                warnings="plate 2: touch-down 9 ms from the kinematic one",
                diagnostic_warnings="plate 1: grf_leg_angle_rms_deg = 12.5 > 8",
            ),
        ]
    )
    steps = pd.DataFrame([r for t in trials["trial_id"] for r in _step_rows(t)])
    failed = pd.DataFrame(
        [{"trial_dir": "/lab/trials/T4", "trial_id": "T4", "error": NASTY_ERROR}],
        columns=FAILED_COLUMNS,
    )
    settings = default_settings().as_dict()
    settings["criteria"]["max_phase_shift_deg"] = 30.0
    manifest = {
        "groundrun_version": "0.1.0",
        "python": "3.11.7",
        "platform": "Linux",
        "started_utc": "2026-12-16T10:00:00+00:00",
        "finished_utc": "2026-12-16T10:05:00+00:00",
        "trials_root": "/lab/trials",
        "options": {"map": None, "check_figures": True},
        "inputs": [
            {"path": "T1/trial.json", "sha256": "a" * 64, "bytes": 10},
            {"path": "T1/force/plates.lvm", "sha256": "b" * 64, "bytes": 20},
            {"path": "T4/trial.json", "sha256": "c" * 64, "bytes": 30},
            {"path": "T4/force/plates.lvm", "sha256": "d" * 64, "bytes": 40},
        ],
        "labs": [{"path": "/lab/lab.json", "sha256": "f" * 64, "trial_dirs": ["trials/T1"]}],
        "settings_source": "lab.toml",
        "settings_digest": "e" * 64,
        "settings": settings,
        "outputs": [],
        "n_trials": 4,
        "n_processed": 3,
        "n_failed": 1,
    }
    return report.ResultsFolder(
        root=Path("results"),
        manifest=manifest,
        steps=steps,
        trials=trials,
        failed=failed,
        trial_dirs={"T<&>1": "/lab/trials/T1", "T2": "/lab/trials/T2", "T3": "/lab/trials/T3"},
    )


class _Elements(HTMLParser):
    """Text and attributes of the elements with an id, and every element's attributes."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack: list[tuple[str, str | None]] = []
        self.text: dict[str, list[str]] = {}
        self.attributes: list[tuple[str, dict]] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.attributes.append((tag, attrs))
        if tag not in ("img", "meta", "link", "br", "input"):
            self.stack.append((tag, attrs.get("id")))
            if attrs.get("id"):
                self.text.setdefault(attrs["id"], [])

    def handle_endtag(self, tag):
        while self.stack:
            top, _ = self.stack.pop()
            if top == tag:
                break

    def handle_data(self, data):
        for _, element_id in self.stack:
            if element_id:
                self.text[element_id].append(data)


def _parse(page: str) -> _Elements:
    parser = _Elements()
    parser.feed(page)
    return parser


def _text(parsed: _Elements, element_id: str) -> str:
    return " ".join(" ".join(parsed.text[element_id]).split())


def test_sections_come_in_the_documented_order(mixed):
    page = report.build_report(mixed)
    positions = [page.index(f'<section id="{name}">') for name in SECTION_ORDER]
    assert positions == sorted(positions)


def test_problems_name_the_failed_trial_with_its_error(mixed):
    text = _text(_parse(report.build_report(mixed)), "problems")
    assert "Failed trials (1)" in text
    assert "T4" in text and NASTY_ERROR in text


def test_rejected_trials_show_each_criterion_with_value_and_threshold(mixed):
    parsed = _parse(report.build_report(mixed))
    text = _text(parsed, "problems")
    assert "Rejected trials (1)" in text
    assert "phase_shift 61.5 deg ≤ 45 deg failed" in text
    for passed in ("cop_outside_plate 0 m ≤ 0 m passed", "speed_difference 0.01 ≤ 0.05 passed"):
        assert passed in text


def test_every_warning_and_diagnostic_is_listed_under_problems(mixed):
    text = _text(_parse(report.build_report(mixed)), "problems")
    assert "Warnings (2, in 1 trials)" in text
    assert "plate 2: touch-down 9 ms from the kinematic one" in text
    assert "plate 1: grf_leg_angle_rms_deg = 12.5 > 8" in text


def test_a_clean_run_says_there_is_no_problem(mixed):
    mixed.trials = mixed.trials.iloc[[0]]
    mixed.failed = mixed.failed.iloc[:0]
    text = _text(_parse(report.build_report(mixed)), "problems")
    assert text.startswith("Problems None:")


def test_counts_equal_the_tables(mixed):
    parsed = _parse(report.build_report(mixed))
    counts = {
        a["data-count"]: int(_text(parsed, f"count-{a['data-count']}"))
        for _, a in parsed.attributes
        if "data-count" in a
    }
    accepted = int(mixed.trials["accepted"].sum())
    assert counts == {
        "found": mixed.manifest["n_trials"],
        "processed": len(mixed.trials),
        "accepted": accepted,
        "rejected": len(mixed.trials) - accepted,
        "failed": len(mixed.failed),
    }


def test_trials_table_has_a_row_and_a_working_link_per_trial(mixed):
    parsed = _parse(report.build_report(mixed))
    rows = [a["data-trial"] for tag, a in parsed.attributes if tag == "tr" and "data-trial" in a]
    assert rows == ["T<&>1", "T2", "T3", "T4"]
    anchors = {a["id"] for tag, a in parsed.attributes if tag == "article"}
    table_links = [
        a["href"][1:]
        for tag, a in parsed.attributes
        if tag == "a" and a.get("href", "").startswith("#trial-")
    ]
    assert set(table_links) == anchors and len(anchors) == 4


def test_trial_ids_and_messages_are_escaped(mixed):
    page = report.build_report(mixed)
    assert "<script>alert(1)</script>" not in page
    assert "T<&>1" not in page and "A<1>" not in page
    parsed = _parse(page)
    assert NASTY_ERROR in _text(parsed, "each-trial")
    assert "T<&>1" in _text(parsed, "trials") and "A<1>" in _text(parsed, "trials")
    scripts = [a for tag, a in parsed.attributes if tag == "script"]
    assert scripts == [{}]  # the page's own script only


def test_intervals_are_shown_where_the_tables_have_them(mixed):
    assert "[4.5, 5.5]" not in report.build_report(mixed)
    mixed.trials["k_hat_mean_ci_low"] = [3.5, 5.5, 4.5]
    mixed.trials["k_hat_mean_ci_high"] = [4.5, 6.5, 5.5]
    mixed.steps["k_hat_ci_low"] = 1.25
    mixed.steps["k_hat_ci_high"] = 9.75
    text = _text(_parse(report.build_report(mixed)), "trials")
    assert "5 [4.5, 5.5]" in text and "6 [5.5, 6.5]" in text
    assert "[1.25, 9.75]" in _text(_parse(report.build_report(mixed)), "each-trial")


def test_settings_that_differ_from_the_defaults_are_listed(mixed):
    text = _text(_parse(report.build_report(mixed)), "run")
    assert "Settings that differ from the defaults (1)" in text
    assert "criteria.max_phase_shift_deg 30.0 45.0" in text
    assert "e" * 64 in text and "lab.toml" in text


def test_each_trial_lists_its_own_input_and_lab_files_with_hashes(mixed):
    parsed = _parse(report.build_report(mixed))
    entries = report.trial_entries(mixed)
    first, failed = _text(parsed, entries[0].anchor), _text(parsed, entries[3].anchor)
    assert "a" * 64 in first and "b" * 64 in first and "c" * 64 not in first
    assert "/lab/lab.json (lab)" in first and "f" * 64 in first and "f" * 64 not in failed
    assert "d" * 64 in failed and "force/plates.lvm" in failed


def test_trial_folders_match_by_their_last_parts():
    inputs = [
        {"path": "T1/trial.json"},
        {"path": "T1/x/points.csv"},
        {"path": "T10/trial.json"},
        {"path": "lab.json"},
    ]
    groups = report.inputs_by_trial_folder(inputs)
    assert [f["path"] for f in groups[PurePath("T1")]] == ["T1/trial.json", "T1/x/points.csv"]
    assert [f["path"] for f in groups[None]] == ["lab.json"]
    assert report.match_trial_folder("/abs/trials/T10", groups) == PurePath("T10")
    assert report.match_trial_folder("trials/T2", groups) is None
    one = report.inputs_by_trial_folder([{"path": "trial.json"}, {"path": "force.csv"}])
    assert report.match_trial_folder("/anywhere/T7", one) == PurePath(".")


def test_markdown_tables_and_notes_become_escaped_html():
    text = "Table 2. OLS < mixed\n\n| model | p |\n|---|---|\n| k̂–GR | 0.01** |\n\nNote: a & b."
    parsed = _parse(f'<div id="x">{report.markdown_to_html(text)}</div>')
    assert _text(parsed, "x") == "Table 2. OLS < mixed model p k̂–GR 0.01** Note: a & b."
    assert [tag for tag, _ in parsed.attributes].count("td") == 2


def _figure_png(width=1320, height=880) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(width / 110, height / 110), dpi=110)
    t = np.linspace(0, 1, 500)
    for i, ax in enumerate(axes.flat):
        ax.plot(t, np.sin(2 * np.pi * (i + 1) * t), label="vertical")
        ax.plot(t, np.cos(2 * np.pi * t), "--", label="fore–aft")
        ax.axvspan(0.2, 0.6, color="0.92", label="window")  # a light band beside white
        ax.set_title(f"panel {i}: k̂ = 5.3")
        ax.legend()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    return buffer.getvalue()


def test_compacted_figure_is_smaller_and_keeps_its_flat_colours():
    original = _figure_png()
    compact = report.compact_figure(original)
    assert len(compact.data) < len(original) / 2
    before = np.asarray(Image.open(io.BytesIO(original)).convert("RGB"), dtype=float)
    after = np.asarray(Image.open(io.BytesIO(compact.data)).convert("RGB"), dtype=float)
    assert after.shape == before.shape == (compact.height, compact.width, 3)
    assert np.array_equal(after[0, 0], before[0, 0])  # the background exactly
    band = np.all(before == round(0.92 * 255), axis=2)
    assert band.mean() > 0.05  # the band is there to be kept
    assert np.abs(after[band] - before[band]).max() <= report.FLAT_COLOUR_TOLERANCE
    difference = np.abs(after - before)
    assert difference.mean() < 1.0  # grey levels of 255
    assert np.mean(difference.max(axis=2) > 48) < 0.005  # few pixels visibly changed


def test_a_figure_of_more_flat_colours_than_the_palette_is_kept_as_written():
    rng = np.random.default_rng(1)
    patches = rng.integers(0, 256, size=(10, 10, 3), dtype=np.uint8)  # 100 flat colours
    buffer = io.BytesIO()
    Image.fromarray(np.kron(patches, np.ones((40, 40, 1), dtype=np.uint8))).save(buffer, "PNG")
    compact = report.compact_figure(buffer.getvalue())
    assert compact.data == buffer.getvalue()


def test_an_unreadable_figure_is_said_on_the_page_not_raised(mixed, tmp_path):
    (tmp_path / "figures" / "trials").mkdir(parents=True)
    (tmp_path / "figures" / "trials" / "T2.png").write_bytes(b"not a png")
    mixed.root = tmp_path
    mixed.trial_figures = {
        "T2": report._read_figure(tmp_path, "figures/trials/T2.png", report.compact_figure)
    }
    text = _text(_parse(report.build_report(mixed)), "each-trial")
    assert "figures/trials/T2.png could not be read" in text


# ----------------------------------------------------------------- from a results folder


def _write_results(folder: Path, mixed: report.ResultsFolder, *, with_figure=True) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    write_csv_atomic(folder / "trials.csv", as_written(mixed.trials, "trials"))
    write_csv_atomic(folder / "steps.csv", as_written(mixed.steps, "steps"))
    write_csv_atomic(folder / "failed.csv", mixed.failed)
    manifest = build_manifest(
        folder, [], load_settings(), started="2026-12-16T10:00:00+00:00", options={}
    )
    manifest.update(outputs=[], n_trials=4, n_processed=3, n_failed=1)
    write_json_atomic(folder / "manifest.json", manifest)
    for trial_id, trial_dir in mixed.trial_dirs.items():
        name = report.safe_name(trial_id)
        write_json_atomic(folder / "provenance" / f"{name}.json", {"trial_dir": trial_dir})
    if with_figure:
        (folder / "figures" / "trials").mkdir(parents=True, exist_ok=True)
        (folder / "figures" / "trials" / "T2.png").write_bytes(_figure_png(660, 440))
        (folder / "figures" / "overlay.png").write_bytes(_figure_png(330, 220))
    return folder


def test_written_report_embeds_every_figure_and_replaces_its_own_page(mixed, tmp_path):
    folder = _write_results(tmp_path / "results", mixed)
    path = report.write_report(folder)
    page = path.read_text(encoding="utf-8")
    sources = [a["data-src"] for tag, a in _parse(page).attributes if tag == "img"]
    assert len(sources) == 2 and all(s.startswith("data:image/png;base64,") for s in sources)
    assert 'src="http' not in page and '<link rel="stylesheet"' not in page
    assert report.is_report(path)
    report.check_report_destination(path)  # a page of ours may be replaced


def test_a_file_that_is_not_a_report_is_not_replaced(tmp_path):
    other = tmp_path / "report.html"
    other.write_text("<html>someone's notes</html>")
    with pytest.raises(Exception, match="not a report groundrun wrote"):
        report.check_report_destination(other)
    report.check_report_destination(other, overwrite=True)


def test_a_folder_without_manifest_is_not_a_results_folder(tmp_path):
    with pytest.raises(DataError, match=r"manifest\.json: not found: not a results folder"):
        report.read_results(tmp_path)


def test_a_manifest_missing_a_key_is_named(mixed, tmp_path):
    folder = _write_results(tmp_path / "results", mixed, with_figure=False)
    manifest = json.loads((folder / "manifest.json").read_text())
    del manifest["inputs"]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DataError, match=r"manifest\.json.*'inputs'"):
        report.read_results(folder)


def test_a_broken_table_is_named_with_its_line(mixed, tmp_path):
    folder = _write_results(tmp_path / "results", mixed, with_figure=False)
    text = (folder / "trials.csv").read_text()
    (folder / "trials.csv").write_text(text.replace(",4.0,", ",four,", 1))
    with pytest.raises(DataError, match=r"trials\.csv: line 2, column 'k_hat_mean'"):
        report.read_results(folder)


def test_a_figure_an_earlier_run_left_is_not_shown(mixed, tmp_path):
    folder = _write_results(tmp_path / "results", mixed)
    (folder / "figures" / "stale_map.png").write_bytes(_figure_png(330, 220))
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["outputs"] = ["figures/overlay.png", "figures/trials/T2.png", "trials.csv"]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    shown = [figure.path for figure in report.read_results(folder).batch_figures]
    assert shown == ["figures/overlay.png"]


def test_a_provenance_record_cut_short_is_named(mixed, tmp_path):
    folder = _write_results(tmp_path / "results", mixed, with_figure=False)
    path = folder / "provenance" / "T2.json"
    path.write_text(path.read_text()[:10])
    with pytest.raises(
        DataError, match=r"provenance/T2\.json: line \d+, column \d+: not valid JSON"
    ):
        report.read_results(folder)
    path.write_text('{"trial_dir": 7}')
    with pytest.raises(DataError, match=r"T2\.json: key 'trial_dir'"):
        report.read_results(folder)
