"""A running ``workmate episode`` stopped from outside (issue 12).

SIGTERM and Ctrl-C (SIGINT) stop it through its ``finally`` blocks: the MCAP log is finished (the standard indexed
reader opens it), ``--log`` and ``--record`` are written, one line says what was written, and the exit code is
128 + the signal's number (143, 130). SIGKILL leaves an MCAP log without its summary and footer, which the standard
reader refuses; ``workmate log recover`` rewrites it into one that it opens, with every message ``read_mcap`` finds
in the killed file.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("mcap_ros2", reason='MCAP logs need the optional extra "ros": pip install "workmate[ros]"')

from mcap.exceptions import McapError  # noqa: E402
from mcap.reader import make_reader  # noqa: E402

from workmate.logs import read_mcap  # noqa: E402

#: The episode writes chunks of 64 KiB: wait for a few of them before stopping it.
ENOUGH_BYTES = 4 * 64 * 1024
WORKMATE = [sys.executable, "-c", "from workmate.cli import main; main()"]


def start(cwd: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([*WORKMATE, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_chunks(proc: subprocess.Popen[str], path: Path, timeout: float = 90.0) -> None:
    """Poll until ``path`` holds a few chunks (the episode is under way), with the process still running."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the episode ended (exit {proc.returncode}) before it could be stopped: {err[-2000:]}")
        if path.exists() and path.stat().st_size >= ENOUGH_BYTES:
            return
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f"{path} did not reach {ENOUGH_BYTES} bytes within {timeout} s")


def standard_read(path: Path) -> tuple[list[tuple[str, int]], Any]:
    """(topic, log time in ns) of every message by the standard indexed reader, and the file's summary."""
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(c.topic, m.log_time) for _, c, m in reader.iter_messages()]
    return messages, summary


def test_sigkill_then_log_recover(tmp_path: Path) -> None:
    proc = start(tmp_path, "episode", "--mcap", "killed.mcap")
    wait_for_chunks(proc, tmp_path / "killed.mcap")
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    killed = tmp_path / "killed.mcap"
    with pytest.raises(McapError):  # no summary, no footer: the standard reader cannot open it
        standard_read(killed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no MCAP footer (unfinished file)"
        found = read_mcap(killed)
    assert len(found) > 500

    done = subprocess.run(
        [*WORKMATE, "log", "recover", "killed.mcap", "out/recovered.mcap"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert f"{len(found)} messages" in done.stdout and "no footer" in done.stdout
    assert done.stderr.strip() == "wrote recovered MCAP log out/recovered.mcap"
    messages, summary = standard_read(tmp_path / "out" / "recovered.mcap")
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == len(messages) == len(found)
    assert sorted(messages) == sorted((topic, round(t * 1e9)) for topic, t, _ in found)
    assert {"/robot_description", "/robot/joint_states", "/human/skeleton"} <= {
        c.topic for c in summary.channels.values()
    }
    # the recovered log decodes as the killed one did
    recovered = read_mcap(tmp_path / "out" / "recovered.mcap")
    first = [m.data for topic, _, m in found if topic == "/safety/min_distance"]
    assert [m.data for topic, _, m in recovered if topic == "/safety/min_distance"] == first

    again = subprocess.run(
        [*WORKMATE, "log", "recover", "killed.mcap", "out/recovered.mcap"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert again.returncode == 2 and "--force" in again.stderr  # the recovery is not overwritten without --force


@pytest.mark.parametrize(("sig", "code", "name"), [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "Ctrl-C")])
def test_a_stopped_episode_finishes_its_files(tmp_path: Path, sig: int, code: int, name: str) -> None:
    args = ["episode", "--mcap", "logs/e.mcap", "--log", "logs/e.json", "--record", "logs/e.npz"]
    proc = start(tmp_path, *args)
    wait_for_chunks(proc, tmp_path / "logs" / "e.mcap")
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "Traceback" not in err, err
    (line,) = err.strip().splitlines()
    assert line.startswith(f"interrupted by {name}") and "workmate episode stopped before it finished" in line
    assert "wrote MCAP log logs/e.mcap (finished: the standard MCAP reader opens it)" in line
    assert "episode log logs/e.json" in line and "recording logs/e.npz" in line

    messages, summary = standard_read(tmp_path / "logs" / "e.mcap")
    assert summary is not None and summary.statistics.message_count == len(messages) > 500
    doc = json.loads((tmp_path / "logs" / "e.json").read_text())
    assert len(doc["t"]) > 10 and doc["t"] == sorted(doc["t"])
    # the episode log and the MCAP log stop at about the same time: both hold everything up to the signal
    t_mcap = max(t for _, t in messages) / 1e9
    assert abs(doc["t"][-1] - t_mcap) < 1.0

    from workmate.perception.files import load_recording

    rec = load_recording(tmp_path / "logs" / "e.npz")
    assert 10 < len(rec) and rec.t[-1] <= t_mcap + 1.0


def test_a_stopped_command_that_wrote_nothing_says_so(tmp_path: Path) -> None:
    proc = start(tmp_path, "experiment", "robustness", "--out", "report")
    time.sleep(2.5)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1] == (
        "interrupted by SIGTERM: workmate experiment robustness stopped before it finished; nothing was written"
    )
    assert not (tmp_path / "report" / "robustness.json").exists()
