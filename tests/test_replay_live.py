"""The real services, live: ``gesturebot up --profile record`` with the default dataflow and its
simulated operator (sentences that make the robot move), then ``gesturebot replay --check`` on the
recording with no other flag passes; so it does after services were killed (SIGKILL) mid-run and
restarted by the runner. The simulator runs at twice real time to keep the test short: a check
is exact whatever the timing, so this changes nothing it verifies."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

from runtime.bus import Bus
from runtime.codec import decode
from schemas import INTENT_ENDED, BtStatus

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.reliability  # about 40 s each on 2 busy cores


def live_compose(tmp_path: Path) -> tuple[Path, Path]:
    """compose.yaml as shipped, but recording to ``tmp_path`` and the simulator at speed 2."""
    out = tmp_path / "session.mcap"
    text = (ROOT / "compose.yaml").read_text()
    changed = text.replace("path=recordings/session-{time}.mcap", f"path={out}").replace(
        "gesturebot service sim_robot --clock wall", "gesturebot service sim_robot --clock wall --set speed=2")
    assert changed.count(str(out)) == 1 and "speed=2" in changed
    path = tmp_path / "compose.yaml"
    path.write_text(changed)
    return path, out


class Live:
    """The runner in the background; what went over the bus, and the services' pids."""

    def __init__(self, compose: Path, bus_config) -> None:
        env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port),
                   MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        self.proc = subprocess.Popen([sys.executable, "-m", "pipelines.cli", "up", "-f", str(compose), "--profile",
                                      "record", "--no-color"], env=env, cwd=ROOT, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
        self.lines: list[str] = []
        self.pids: dict[str, int] = {}
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        self.seen: Counter = Counter()
        self.ended: set[str] = set()
        self.bus = Bus(bus_config)
        self.bus.subscribe(f"{bus_config.namespace}/**", self._heard)

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)
            m = re.match(r"\[gesturebot\] (\w+) started \(pid (\d+)\)", line)
            if m:
                self.pids[m.group(1)] = int(m.group(2))

    def _heard(self, key: str, payload: bytes) -> None:
        topic = key.split("/", 1)[1]
        self.seen[topic] += 1
        if topic == "bt/status":
            status = decode(payload, BtStatus)
            if status.intent_id and status.state in INTENT_ENDED:
                self.ended.add(status.intent_id)

    def wait(self, what: str, condition, timeout: float = 90.0) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            assert self.proc.poll() is None, f"the runner exited while waiting for {what}:\n" + "".join(self.lines)
            assert time.monotonic() < deadline, f"no {what} after {timeout} s: {dict(self.seen)}\n" + "".join(self.lines[-40:])
            time.sleep(0.05)

    def kill(self, service: str) -> None:
        """SIGKILL the service; returns once the runner has started it again."""
        old = self.pids[service]
        os.killpg(old, signal.SIGKILL)
        self.wait(f"restart of {service}", lambda: self.pids[service] != old)

    def stop(self) -> str:
        self.bus.close()
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
        self.proc.wait(timeout=60)
        self.reader.join(timeout=5)
        return "".join(self.lines)


def check(recording: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipelines.cli", "replay", str(recording), "--check"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


def test_a_live_session_replays_exactly(tmp_path, bus_config):
    compose, out = live_compose(tmp_path)
    live = Live(compose, bus_config)
    try:
        # the default script's sentences: a pick (the robot moves) and more after it
        live.wait("robot task", lambda: live.seen["robot/cmd"] >= 1 and live.ended)
        live.wait("second sentence", lambda: live.seen["intent"] >= 2)
    finally:
        log = live.stop()
    r = check(out)
    assert r.returncode == 0, r.stdout + r.stderr + log[-3000:]
    for service in ("hand_source", "static_classifier", "swipe_detector", "intent_fuser", "bt_executor",
                    "pose_source"):
        assert re.search(rf"{service}\s+ok\s+1 lifetime", r.stdout), r.stdout
    assert int(re.search(r"(\d+) intent\b", r.stdout).group(1)) >= 2, r.stdout
    assert int(re.search(r"OK: (\d+) outputs", r.stdout).group(1)) > 1000, r.stdout


@pytest.mark.slow  # the plain live session stays in the default suite; this one adds restarts
def test_a_live_session_with_services_killed_and_restarted_replays_exactly(tmp_path, bus_config):
    compose, out = live_compose(tmp_path)
    live = Live(compose, bus_config)
    try:
        # the executor dies mid-motion (its restart reads the run's journal), the fuser and the
        # hand source mid-sentence: each restarted lifetime is rebuilt from what it started from
        live.wait("robot motion", lambda: live.seen["robot/cmd"] >= 1)
        live.kill("bt_executor")
        live.kill("intent_fuser")
        intents = live.seen["intent"]
        live.kill("hand_source")
        live.wait("a sentence after the restarts", lambda: live.seen["intent"] > intents, timeout=120)
        live.wait("robot motion after the restarts", lambda: live.seen["robot/cmd"] >= 2)
    finally:
        log = live.stop()
    r = check(out)
    assert r.returncode == 0, r.stdout + r.stderr + log[-3000:]
    for service in ("bt_executor", "intent_fuser", "hand_source"):
        assert re.search(rf"{service}\s+ok\s+2 lifetime", r.stdout), r.stdout
