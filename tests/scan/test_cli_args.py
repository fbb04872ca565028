"""The reusable scan options (``groundrun map`` and ``groundrun perturb --map``)."""

from __future__ import annotations

import argparse
import os
import signal
import threading
import time

import numpy as np
import pytest

from pipeline.errors import UsageError
from pipeline.scan.cli_args import (
    add_backend_arguments,
    add_grid_arguments,
    backend_from_args,
    execution_from_args,
    grid_from_args,
    sigterm_as_interrupt,
)


def parse(*argv):
    parser = argparse.ArgumentParser()
    add_grid_arguments(parser)
    add_backend_arguments(parser)
    return parser.parse_args(list(argv))


def test_defaults_are_the_papers_domain_on_24_points_per_axis():
    grid = grid_from_args(parse())
    assert grid.policy == "aperture" and grid.shape == (24, 24, 24)
    coords = grid.coords()
    assert (
        coords["k_hat"][[0, -1]].tolist(),
        coords["phi0_deg"][[0, -1]].tolist(),
        coords["energy_hat"][[0, -1]].tolist(),
    ) == (
        [2.0, 10.0],
        [45.0, 80.0],
        [1.5, 15.0],
    )
    assert backend_from_args(parse()) == {
        "backend": "pool",
        "workers": None,
        "scheduler": None,
        "scan_dir": None,
        "progress": True,
    }


def test_per_axis_counts_override_n_and_attack_scans_alpha0():
    grid = grid_from_args(
        parse(
            "--policy",
            "attack",
            "--alpha0-range",
            "40",
            "85",
            "--n",
            "5",
            "--n-alpha0",
            "7",
            "--n-energy",
            "3",
        )
    )
    assert grid.dims == ("k_hat", "alpha0_deg", "energy_hat") and grid.shape == (5, 7, 3)
    np.testing.assert_array_equal(grid.coords()["alpha0_deg"], np.linspace(40, 85, 7))


def test_workers_or_scheduler_select_dask():
    assert backend_from_args(parse("--workers", "3"))["backend"] == "dask"
    chosen = backend_from_args(
        parse("--scheduler", "tcp://10.0.0.1:8786", "--quiet", "--scan-dir", "x")
    )
    assert (
        chosen["backend"] == "dask"
        and chosen["scheduler"] == "tcp://10.0.0.1:8786"
        and not chosen["progress"]
    )
    with pytest.raises(SystemExit):
        parse("--workers", "2", "--scheduler", "tcp://h:8786")
    with pytest.raises(UsageError):
        backend_from_args(parse("--workers", "0"))


@pytest.mark.parametrize(
    "argv",
    [
        ("--policy", "attack"),
        ("--policy", "attack", "--alpha0-range", "40", "80", "--phi0-range", "45", "80"),
        ("--alpha0-range", "40", "80"),
    ],
)
def test_angle_range_must_belong_to_the_policy(argv):
    with pytest.raises(UsageError):
        grid_from_args(parse(*argv))


def test_bad_ranges_are_usage_errors_naming_the_command_line():
    with pytest.raises(UsageError, match="command line: key 'energy_hat'"):
        grid_from_args(parse("--energy-range", "15", "1.5"))


def parse_batch(*argv):
    parser = argparse.ArgumentParser()
    add_backend_arguments(parser, scan_dir=False, pool_size=True, quiet=False)
    return parser.parse_args(list(argv))


def test_batch_execution_options_share_the_scan_backends():
    assert execution_from_args(parse_batch()) == {
        "backend": "pool",
        "workers": None,
        "scheduler": None,
    }
    assert execution_from_args(parse_batch("--processes", "3"))["workers"] == 3
    assert execution_from_args(parse_batch("--workers", "2")) == {
        "backend": "dask",
        "workers": 2,
        "scheduler": None,
    }
    with pytest.raises(UsageError, match="--processes must be at least 1"):
        execution_from_args(parse_batch("--processes", "0"))
    # the batch commands have no scan directory or progress switch, the scans no pool size
    with pytest.raises(SystemExit):
        parse_batch("--scan-dir", "x")
    with pytest.raises(SystemExit):
        parse("--processes", "2")


def test_workers_and_scheduler_exclude_each_other_everywhere():
    for parser_of in (parse, parse_batch):
        with pytest.raises(SystemExit):
            parser_of("--workers", "2", "--scheduler", "tcp://h:8786")


def test_sigterm_inside_the_block_stops_like_ctrl_c_and_the_handler_is_restored():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        with sigterm_as_interrupt():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the signal arrives long before this ends
    assert signal.getsignal(signal.SIGTERM) is before


def test_sigterm_handler_is_left_alone_outside_the_main_thread():
    seen = []

    def body():
        with sigterm_as_interrupt():
            seen.append(signal.getsignal(signal.SIGTERM))

    before = signal.getsignal(signal.SIGTERM)
    worker = threading.Thread(target=body)
    worker.start()
    worker.join()
    assert seen == [before]
