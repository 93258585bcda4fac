"""The live viewer is worth opening: paced at real time, kept serving with --wait,
and what the default command prints is true (issue 12, item 7)."""

import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request

import numpy as np

from drake_mm.cli.app import main


def test_default_run_points_to_the_replay_and_serves_nothing(tmp_path, capsys):
    code = main(["simulate", "paper_5dof", "--scenario_text", "{duration: 0.2}", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 0
    replay = tmp_path / "replay.html"
    assert replay.stat().st_size > 10000
    assert f"open {replay.resolve().as_uri()}" in err
    assert "Meshcat is live" not in err and "http://" not in err


def test_live_run_is_paced_at_real_time_and_equal_to_an_unpaced_one(tmp_path, capsys):
    text = "{duration: 0.8}"
    start = time.perf_counter()
    assert main(["simulate", "paper_5dof", "--scenario_text", text, "--out", str(tmp_path / "paced"),
                 "--live", "--meshcat-port", "0"]) == 0
    paced_wall = time.perf_counter() - start
    err = capsys.readouterr().err
    assert re.search(r"Meshcat is live at http://localhost:\d+", err), err
    assert main(["simulate", "paper_5dof", "--scenario_text", text, "--out", str(tmp_path / "fast"),
                 "--no-replay"]) == 0
    paced = json.loads((tmp_path / "paced" / "summary.json").read_text())
    fast = json.loads((tmp_path / "fast" / "summary.json").read_text())
    assert paced["wall_time_s"] >= 0.75 and fast["wall_time_s"] < 0.5 and paced_wall >= 0.75
    assert paced["steps"] == fast["steps"]
    with np.load(tmp_path / "paced" / "log.npz") as a, np.load(tmp_path / "fast" / "log.npz") as b:
        assert all(np.array_equal(a[k], b[k]) for k in b.files)


def test_wait_keeps_the_viewer_serving_until_ctrl_c(tmp_path):
    cmd = [sys.executable, "-m", "drake_mm.cli", "simulate", "paper_5dof", "--scenario_text", "{duration: 0.2}",
           "--out", str(tmp_path), "--live", "--wait", "--realtime-rate", "0", "--meshcat-port", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        url, lines = None, []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"serving (http://\S+)", line)
            if m:
                url = m.group(1)
                break
        assert url, "".join(lines)
        assert (tmp_path / "summary.json").exists()   # the run is over and written ...
        time.sleep(1.0)
        assert proc.poll() is None                      # ... and the viewer still serves
        with urllib.request.urlopen(url, timeout=10) as page:
            assert b"meshcat" in page.read().lower()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
