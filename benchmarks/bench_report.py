"""Benchmark: writing ``report.html`` for a results folder, and what a browser does with it.

Run: ``.venv/bin/python benchmarks/bench_report.py RESULTS [--repeats N] [--replicate K] [--browser]``

``RESULTS`` is a results folder of ``groundrun run`` (for example of 125 synthetic trials:
``groundrun synth --n 125 --seed 7 --out T && groundrun run T --out RESULTS``). With
``--replicate K`` the folder is first copied K times over into one of K times the trials
(trial ids suffixed ``_r1`` ...; their figures, steps, provenance and manifest inputs
copied with them), so that a page of 500 trials is measured without processing 500.

Printed: the median wall-clock and CPU time of :func:`pipeline.workflow.report.write_report`
over the repeats, split into reading (with the check figures' re-encoding) and building,
and the page's size. With ``--browser``: headless Chromium (the system's) loads the page;
the time to the load event, how many images are decoded right after it (the lazy
loading), the JS heap, and the time to decode every image when forced.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pipeline.fileio import write_csv_atomic, write_json_atomic  # noqa: E402
from pipeline.workflow import report  # noqa: E402
from pipeline.workflow.outputs import safe_name  # noqa: E402


def replicate(source: Path, destination: Path, times: int) -> Path:
    """``source`` copied ``times`` times over into one results folder at ``destination``."""
    manifest = json.loads((source / "manifest.json").read_text())
    tables = {n: pd.read_csv(source / f"{n}.csv") for n in ("trials", "steps", "failed")}
    out = {n: [] for n in tables}
    inputs = []
    for k in range(1, times + 1):
        suffix = f"_r{k}"
        for name, table in tables.items():
            copy = table.copy()
            copy["trial_id"] = copy["trial_id"].astype(str) + suffix
            if name == "failed":
                copy["trial_dir"] = copy["trial_dir"].astype(str) + suffix
            out[name].append(copy)
        for trial_id in tables["trials"]["trial_id"].astype(str):
            new_id = safe_name(trial_id + suffix)
            record = json.loads((source / "provenance" / f"{safe_name(trial_id)}.json").read_text())
            write_json_atomic(
                destination / "provenance" / f"{new_id}.json",
                {"trial_dir": record["trial_dir"] + suffix},
            )
            figure = source / "figures" / "trials" / f"{safe_name(trial_id)}.png"
            if figure.is_file():
                (destination / "figures" / "trials").mkdir(parents=True, exist_ok=True)
                shutil.copyfile(figure, destination / "figures" / "trials" / f"{new_id}.png")
        for entry in manifest["inputs"]:
            first, _, rest = entry["path"].partition("/")
            inputs.append({**entry, "path": f"{first}{suffix}/{rest}" if rest else entry["path"]})
    for name, parts in out.items():
        write_csv_atomic(destination / f"{name}.csv", pd.concat(parts, ignore_index=True))
    for path in (source / "figures").glob("*.png"):
        shutil.copyfile(path, destination / "figures" / path.name)
    shutil.copytree(source / "stats", destination / "stats", dirs_exist_ok=True)
    manifest.update(
        inputs=inputs,
        n_trials=manifest["n_trials"] * times,
        n_processed=manifest["n_processed"] * times,
        n_failed=manifest["n_failed"] * times,
    )
    write_json_atomic(destination / "manifest.json", manifest)
    return destination


def time_report(folder: Path, repeats: int, workers: int | None) -> dict:
    walls, cpus, reads, builds = [], [], [], []
    page = folder / "report.html"
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        results = report.read_results(folder, workers=workers)
        read = time.perf_counter()
        text = report.build_report(results)
        built = time.perf_counter()
        report.write_text_atomic(page, text)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
        reads.append(read - wall)
        builds.append(built - read)
    return {
        "trials": len(results.trials) + len(results.failed),
        "wall_s": statistics.median(walls),
        "cpu_s": statistics.median(cpus),
        "read_s": statistics.median(reads),
        "build_s": statistics.median(builds),
        "bytes": page.stat().st_size,
        "page": page,
    }


def browser_measure(page: Path) -> dict:
    from playwright.sync_api import sync_playwright

    executable = os.environ.get("GROUNDRUN_CHROMIUM") or shutil.which("chromium")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable, headless=True)
        tab = browser.new_page(viewport={"width": 1280, "height": 900})
        client = tab.context.new_cdp_session(tab)
        client.send("Performance.enable")
        started = time.perf_counter()
        tab.goto(page.as_uri(), wait_until="load")
        loaded = time.perf_counter() - started
        tab.wait_for_timeout(500)
        count = "images => images.filter(i => i.complete && i.naturalWidth > 0).length"
        decoded_at_load = tab.eval_on_selector_all("img", count)
        total = tab.locator("img").count()
        metrics = {m["name"]: m["value"] for m in client.send("Performance.getMetrics")["metrics"]}
        started = time.perf_counter()
        tab.evaluate(
            "() => Promise.all([...document.querySelectorAll('img')].map(i => {"
            " if (i.dataset.src) { i.src = i.dataset.src; } return i.decode(); }))"
        )
        decode_all = time.perf_counter() - started
        browser.close()
    return {
        "load_s": loaded,
        "images": total,
        "decoded_at_load": decoded_at_load,
        "js_heap_mb": metrics.get("JSHeapUsedSize", float("nan")) / 1e6,
        "decode_all_s": decode_all,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--replicate", type=int, default=1)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--browser", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.results
        if args.replicate > 1:
            folder = replicate(args.results, Path(scratch) / "results", args.replicate)
        measured = time_report(folder, args.repeats, args.workers)
        print(
            f"{measured['trials']} trials: report written in {measured['wall_s']:.2f} s wall "
            f"(median of {args.repeats}; CPU {measured['cpu_s']:.2f} s; reading with the "
            f"figures' re-encoding {measured['read_s']:.2f} s, building {measured['build_s']:.2f} s), "
            f"{measured['bytes'] / 1e6:.1f} MB"
        )
        if args.browser:
            b = browser_measure(measured["page"])
            print(
                f"Chromium: load event after {b['load_s']:.2f} s; {b['decoded_at_load']} of "
                f"{b['images']} images decoded at load; JS heap {b['js_heap_mb']:.0f} MB; "
                f"every image decoded when forced in {b['decode_all_s']:.2f} s"
            )
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
