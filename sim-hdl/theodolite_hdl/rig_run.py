"""Run the live virtual rig: `python -m theodolite_hdl.rig_run '<RigConfig as JSON>'`.

Builds tb_ccpu_rig under Verilator (cached per parameter set, from the bench's file list),
runs theodolite_hdl.rig_bench in a temporary directory and, once the pty and the control
socket exist, prints `port: /dev/pts/N`, `control: PATH` and `setup: PATH` (the scene's setup
file, a perfect calibration) on stdout; everything else (the build, the simulator's log) goes
to stderr. Runs until the control socket's `quit`, SIGTERM or SIGINT, or the death of the
process that started it (PR_SET_PDEATHSIG, here and in the simulator: nothing is orphaned),
then removes its directory. theodolite.dev.rig starts and talks to it.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import threading
import time
from dataclasses import asdict
from pathlib import Path

from theodolite.laser.scene import Scene
from theodolite.laser.setup import save_setup
from theodolite_hdl.ccpu_run import CCPU_RTL
from theodolite_hdl.hdl_runner import build_bench, run_bench
from theodolite_hdl.rig_bench import CONFIG_ENV, PARENT_ENV, READY_FILE, RigConfig, die_with_parent

TOPLEVEL = "tb_ccpu_rig"
SIMULATOR = "verilator"
READY_TIMEOUT_S = 120.0  # from the simulator's start to its ready file
STOP_WAIT_S = 5.0  # after SIGTERM to the simulator, before SIGKILL


def build(config: RigConfig) -> Path:
    return build_bench(TOPLEVEL, CCPU_RTL, config.bench().hdl_parameters(), SIMULATOR)


class _Stop(Exception):
    """SIGTERM or SIGINT: stop the simulator and clean up."""


def _raise_stop(*_) -> None:
    raise _Stop


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m theodolite_hdl.rig_run '<RigConfig JSON>'", file=sys.stderr)
        return 2
    die_with_parent()
    os.environ[PARENT_ENV] = str(os.getpid())  # the simulator's parent, for its own check
    config = RigConfig(**json.loads(args[0]))
    announce = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # the build's and the simulator's output stay off the announcement channel
    signal.signal(signal.SIGTERM, _raise_stop)
    signal.signal(signal.SIGINT, _raise_stop)
    with tempfile.TemporaryDirectory(prefix="ccpu-rig-") as tmp:
        run_dir = Path(tmp)
        sim_pid: list[int] = []
        try:
            return _run(config, run_dir, announce, sim_pid)
        except _Stop:
            return 0
        finally:
            _stop_simulator(sim_pid)


def _run(config: RigConfig, run_dir: Path, announce, sim_pid: list[int]) -> int:
    config.control = str(run_dir / "control.sock")
    config_path = run_dir / "rig_config.json"
    config_path.write_text(json.dumps(asdict(config)))
    setup_path = run_dir / "setup.toml"
    save_setup(Scene(config.bench().scene_config()).setup(), setup_path)
    build(config)
    failure: list[BaseException] = []

    def simulate() -> None:
        try:
            run_bench(
                TOPLEVEL,
                CCPU_RTL,
                "theodolite_hdl.rig_bench",
                config.bench().hdl_parameters(),
                seed=int(config.scene.get("seed", 1)),
                extra_env={CONFIG_ENV: str(config_path)},
                test_dir=run_dir,
                simulator=SIMULATOR,
                prebuilt=True,
            )
        except BaseException as exc:  # reported by the main thread
            failure.append(exc)

    thread = threading.Thread(target=simulate, name="rig-simulator", daemon=True)
    thread.start()
    ready = run_dir / READY_FILE
    deadline = time.monotonic() + READY_TIMEOUT_S
    while not ready.exists():
        if not thread.is_alive() or time.monotonic() > deadline:
            print(
                f"error: the rig's simulator did not start: {failure or 'timeout'}", file=announce
            )
            announce.flush()
            return 1
        time.sleep(0.05)
    info = json.loads(ready.read_text())
    sim_pid.append(int(info["pid"]))
    print(f"port: {info['port']}", file=announce)
    print(f"control: {info['control']}", file=announce)
    print(f"setup: {setup_path}", file=announce)
    announce.flush()
    while thread.is_alive():
        thread.join(0.5)
    return 1 if failure else 0


def _stop_simulator(sim_pid: list[int]) -> None:
    for pid in sim_pid:
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            continue
        deadline = time.monotonic() + STOP_WAIT_S
        while time.monotonic() < deadline:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


if __name__ == "__main__":
    sys.exit(main())
