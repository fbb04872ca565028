"""The installed package works outside an editable checkout.

A lab installs a wheel into a read-only environment, not ``pip install -e``. This test builds the
wheel from a copy of the tracked sources, installs it (without dependencies: they come from the
test environment through a ``.pth`` file, so nothing is downloaded) into a fresh virtual
environment whose ``site-packages`` is then made read-only, and runs the command line from another
folder: package data (default settings, segment tables, JSON Schemas) must resolve from the
installed package, and numba's cache must fall back to the user's cache folder so that a second
run is warm.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


def _tracked_sources(destination: Path) -> None:
    """Copy the files git tracks (as they are in the working tree) to ``destination``."""
    listed = subprocess.run(
        ["git", "ls-files", "-z"], cwd=REPO_ROOT, capture_output=True, check=True
    ).stdout.split(b"\0")
    for name in filter(None, listed):
        source = REPO_ROOT / os.fsdecode(name)
        if source.is_file():
            target = destination / os.fsdecode(name)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)


def _read_only_runner(site_packages: Path) -> list[str]:
    """A command prefix under which ``site_packages`` cannot be written, or skip.

    A non-root user is refused by the permission bits; root ignores them, so for root the
    command runs in a private mount namespace with ``site_packages`` bind-mounted read-only.
    """
    if os.geteuid() != 0:
        for path in [site_packages, *site_packages.rglob("*")]:
            if not path.is_symlink():
                path.chmod(path.stat().st_mode & ~0o222)
        return []
    if shutil.which("unshare") is None:
        pytest.skip("running as root and 'unshare' is missing: cannot make site-packages read-only")
    script = (
        'mount --bind "$0" "$0" && mount -o remount,bind,ro "$0" && '
        'if touch "$0/.probe" 2>/dev/null; then exit 97; fi; exec "$@"'
    )
    probe = subprocess.run(
        ["unshare", "-m", "sh", "-c", script, str(site_packages), "true"], capture_output=True
    )
    if probe.returncode != 0:
        pytest.skip(
            "running as root and a read-only bind mount is not allowed here "
            f"(unshare -m exited {probe.returncode}: {probe.stderr.decode().strip()})"
        )
    return ["unshare", "-m", "sh", "-c", script, str(site_packages)]


def test_wheel_installed_read_only_runs_synth_run_and_fixed_point_with_a_warm_second_run(
    tmp_path,
):
    source = tmp_path / "source"
    _tracked_sources(source)
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "-w", str(wheels), str(source)],
        check=True, capture_output=True,
    )  # fmt: skip
    (wheel,) = wheels.glob("groundrun-*.whl")

    environment = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(environment)
    python = environment / "bin" / "python"
    subprocess.run(
        [str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
        check=True, capture_output=True,
    )  # fmt: skip
    site_packages = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True, capture_output=True, text=True,
        ).stdout.strip()
    )  # fmt: skip
    # the dependencies, from the environment running the tests (after the package itself)
    (site_packages / "zz_test_dependencies.pth").write_text(
        sysconfig.get_paths()["purelib"] + "\n", encoding="utf-8"
    )
    runner = _read_only_runner(site_packages)

    workdir = tmp_path / "elsewhere"
    workdir.mkdir()
    home = tmp_path / "home"
    home.mkdir()
    env = {
        "PATH": f"{environment / 'bin'}:{os.environ.get('PATH', '/usr/bin:/bin')}",
        "HOME": str(home),
        "NUMBA_DEBUG_CACHE": "1",
    }
    env.pop("NUMBA_CACHE_DIR", None)
    for name in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE"):
        if name in os.environ:
            env[name] = os.environ[name]
    groundrun = str(environment / "bin" / "groundrun")

    def run(*args: str) -> str:
        done = subprocess.run(
            [*runner, groundrun, *args], cwd=workdir, env=env, capture_output=True, text=True
        )
        assert done.returncode == 0, f"groundrun {' '.join(args)}: {done.stderr[-2000:]}"
        return done.stdout + done.stderr

    located = subprocess.run(
        [*runner, str(python), "-c",
         "import pipeline, pipeline.schemas as s, pipeline.settings as t;"
         "print(pipeline.__file__); print(s.SCHEMA_DIR); print(t.DEFAULTS_PATH)"],
        cwd=workdir, env=env, capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    assert all(str(site_packages) in line for line in located), located
    assert not (site_packages / ".probe").exists()

    run("synth", "--n", "2", "--seed", "5", "--out", "trials")
    assert (workdir / "trials").is_dir()
    run("run", "trials", "--out", "results", "--quiet")
    assert (workdir / "results" / "trials.csv").is_file()
    fixed_point = run("fixed-point", "--k-hat", "5.3", "--phi0", "65", "--energy", "10")
    assert "status               ok" in fixed_point
    assert list((home / ".cache" / "numba").rglob("*.nbi")), "numba cached nothing for the user"
    assert not list(site_packages.rglob("*.nbi")), "numba wrote into site-packages"

    second = run("fixed-point", "--k-hat", "5.3", "--phi0", "65", "--energy", "10")
    assert "data saved" not in second, "the second run compiled again: the cache is not warm"
    assert "data loaded" in second
