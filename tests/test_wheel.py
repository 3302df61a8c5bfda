"""The host package as a lab machine gets it: a wheel of host/ installed into a fresh venv outside
the checkout, its user-facing commands run from a temporary directory.

The fresh venv takes the pinned dependencies (numpy, scipy, pyserial, matplotlib, tqdm) from
.venv through a .pth line, since PyPI is not the thing under test; `pip check` then confirms
they satisfy what the wheel declares. .venv's own editable installs (theodolite, theodolite_hdl)
are not visible there: their .pth files are only read in .venv itself.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from conftest import REPO

TIMEOUT_S = 300


class Installed:
    def __init__(self, root: Path):
        self.root = root
        self.bin = root / "venv" / "bin"
        self.work = root / "work"
        self.work.mkdir()
        self.env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
        self.env.pop("THEODOLITE_CHECKOUT", None)
        self.env["PATH"] = f"{self.bin}{os.pathsep}{self.env.get('PATH', '')}"

    def run(self, *args: str, check: bool = True) -> subprocess.CompletedProcess:
        proc = subprocess.run(
            [str(self.bin / "theodolite"), *args],
            cwd=self.work,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
        )
        if check:
            assert proc.returncode == 0, f"{args}: {proc.stdout}\n{proc.stderr}"
        return proc

    def python(self, code: str) -> str:
        proc = subprocess.run(
            [str(self.bin / "python"), "-c", code],
            cwd=self.work,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            check=True,
        )
        return proc.stdout.strip()


def _pip(*args: str) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q", *args],
        check=True,
        timeout=TIMEOUT_S,
    )


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Installed:
    root = tmp_path_factory.mktemp("wheel")
    dist = root / "dist"
    _pip("wheel", "--no-deps", "--no-build-isolation", "-w", str(dist), str(REPO / "host"))
    (wheel,) = dist.glob("theodolite-*.whl")
    subprocess.run(
        [sys.executable, "-m", "venv", "--without-pip", str(root / "venv")],
        check=True,
        timeout=TIMEOUT_S,
    )
    fresh = root / "venv" / "bin" / "python"
    _pip("--python", str(fresh), "install", "--no-deps", str(wheel))
    site = subprocess.run(
        [str(fresh), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    Path(site, "theodolite-deps-from-dev-venv.pth").write_text(
        sysconfig.get_paths()["purelib"] + "\n"
    )
    _pip("--python", str(fresh), "check")
    return Installed(root)


@pytest.mark.host
def test_the_installed_package_is_the_wheel_not_the_checkout(installed):
    where = Path(installed.python("import theodolite; print(theodolite.__file__)"))
    assert installed.root in where.parents and REPO not in where.parents
    assert installed.python("import importlib.util as u; print(u.find_spec('theodolite_hdl'))") == (
        "None"
    )


@pytest.mark.host
def test_every_group_explains_itself(installed):
    assert "IR bearing" in installed.run("--help").stdout
    for group in ("bearing", "laser", "sim", "bench", "examples"):
        out = installed.run(group, "--help").stdout
        assert "COMMAND" in out, group
    assert "--robot-seed" in installed.run("bearing", "simulate-dataset", "--help").stdout


def _example(installed: Installed, name: str) -> Path:
    for line in installed.run("examples", "list").stdout.splitlines():
        path = Path(line.split()[0])
        if path.name == name:
            assert path.exists() and REPO not in path.parents
            return path
    raise AssertionError(f"examples list does not name {name}")


@pytest.mark.host
def test_calibrate_evaluate_and_export_on_the_shipped_dataset(installed):
    data = _example(installed, "mona-robot1-paper.csv")
    out = installed.run("bearing", "calibrate", str(data), "--mode", "eta-lambda", "-o", "w.json")
    assert "scored with the firmware kernel" in out.stdout
    report = json.loads(
        installed.run("bearing", "evaluate", str(data), "--weights", "w.json", "--json").stdout
    )
    assert report["engine"] == "kernel"  # the bit-exact kernel ships in the package
    uncalibrated = json.loads(installed.run("bearing", "evaluate", str(data), "--json").stdout)
    assert report["rms_deg"] < uncalibrated["rms_deg"] / 2
    installed.run("bearing", "export-eeprom", "w.json", "-o", "w.eep")
    assert (installed.work / "w.eep").read_text().startswith(":")


@pytest.mark.host
def test_laser_triangulate_error_and_replay_of_the_shipped_session(installed):
    fix = json.loads(
        installed.run(
            "laser", "triangulate", "--baseline", "400", "--angles", "80,80,0", "--json"
        ).stdout
    )
    assert fix["position_mm"][0] > 0
    err = json.loads(
        installed.run(
            "laser",
            "error",
            "--position",
            "1000,0,0",
            "--baseline",
            "400",
            "--samples",
            "2000",
            "--json",
        ).stdout
    )
    assert len(err["mc_std_mm"]) == 3
    session = _example(installed, "ccpu-session.ndjson")
    replay = installed.run("laser", "replay", str(session))
    fixes = [json.loads(line) for line in replay.stdout.splitlines()]
    assert fixes and all(f["status"].startswith("ok") for f in fixes)
    assert "the session logged" in replay.stderr


@pytest.mark.host
def test_what_needs_the_checkout_says_so_in_one_line(installed):
    for args in (("sim", "board"), ("laser", "simulate", "--position", "1000,0,0")):
        proc = installed.run(*args, check=False)
        assert proc.returncode == 2, args
        errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
        assert len(errors) == 1 and "checkout" in errors[0] and "Traceback" not in proc.stderr
        assert proc.stderr.strip().splitlines()[-1] == errors[0]
    proc = installed.run("--checkout", str(installed.work), "sim", "board", check=False)
    assert proc.returncode == 2 and "is not a theodolite checkout" in proc.stderr


@pytest.mark.avr
def test_bearing_info_against_the_virtual_board_started_from_the_checkout(installed, virtual_board):
    out = installed.run("bearing", "info", "--port", virtual_board.port).stdout
    assert "firmware" in out and "schema 0x" in out
