"""The runner: restart after SIGKILL within 2 s, liveliness health gating, ordered stop with
SIGTERM then SIGKILL, refusal of unknown service modules at start time."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.waits import wait_for

ROOT = Path(__file__).resolve().parent.parent

PIDFILE_LOOP = "import os, sys, time; open(sys.argv[1], 'a').write(str(os.getpid()) + ' '); time.sleep(60)"
# Declares a liveliness token like a real service, then idles until SIGTERM.
TOKEN_SERVICE = ("import signal, sys, time; from runtime.bus import Bus; from runtime.config import load_bus_config; "
                 "b = Bus(load_bus_config()); time.sleep(float(sys.argv[2])); b.declare_health(sys.argv[1]); "
                 "print('token', sys.argv[1], flush=True); "
                 "signal.signal(signal.SIGTERM, lambda *_: (b.close(), sys.exit(0))); time.sleep(60)")
STUBBORN = ("import os, signal, sys, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
            "open(sys.argv[1], 'w').write('up, awaiting ' + os.environ['GB_AWAIT_HEALTHY']); time.sleep(60)")


def up(tmp_path: Path, compose: str, bus_config, *extra: str) -> subprocess.Popen:
    (tmp_path / "compose.yaml").write_text(compose)
    env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port),
               PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "pipelines.cli", "up", "-f", str(tmp_path / "compose.yaml"),
                             "--no-color", *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env, cwd=ROOT, start_new_session=True)


def pids(path: Path) -> list[int]:
    return [int(x) for x in path.read_text().split()] if path.exists() else []


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is not alive
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def stop(proc: subprocess.Popen, timeout: float = 20) -> str:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGINT)
    out, _ = proc.communicate(timeout=timeout)
    return out


def test_sigkilled_on_failure_service_restarts_within_2s(tmp_path, bus_config):
    pidfile = tmp_path / "pids"
    proc = up(tmp_path, f"""
services:
  worker:
    command: [python, -c, "{PIDFILE_LOOP}", "{pidfile}"]
    restart: on-failure
    stop_grace_period: 2s
""", bus_config)
    try:
        first = wait_for(lambda: pids(pidfile), 20)
        assert first, "service never started"
        victim = first[0]
        t0 = time.monotonic()
        os.kill(victim, signal.SIGKILL)
        new = wait_for(lambda: [p for p in pids(pidfile) if p != victim and alive(p)], 2.0)
        elapsed = time.monotonic() - t0
        assert new, "no new worker within 2 s of SIGKILL"
        print(f"restart after SIGKILL: new pid alive after {elapsed * 1000:.0f} ms")
        assert not alive(victim)
    finally:
        out = stop(proc)
    assert "killed by SIGKILL; restarting" in out, out
    assert proc.returncode == 0, out
    assert not any(alive(p) for p in pids(pidfile))


def test_restart_no_and_max_attempts(tmp_path, bus_config):
    proc = up(tmp_path, """
services:
  once:
    command: [python, -c, "import sys; print('bye'); sys.exit(3)"]
    restart: "no"
  refuses:
    command: [python, -c, "import sys; print('bad config'); sys.exit(2)"]
    restart: always
  flaky:
    command: [python, -c, "import sys; print('flaky run'); sys.exit(1)"]
    restart: on-failure
    deploy: {restart_policy: {delay: 10ms, max_attempts: 2}}
""", bus_config)
    out, _ = proc.communicate(timeout=30)
    assert out.count("flaky run") == 3, out  # first run + 2 restarts
    assert "gave up after max_attempts" in out
    assert out.count("bad config") == 1 and "refused its configuration: not restarted" in out
    assert re.search(r"^once +\| bye$", out, re.M), out
    assert proc.returncode == 1  # something failed


def test_healthy_dependency_and_ordered_stop(tmp_path, bus_config):
    stubborn_file = tmp_path / "stubborn"
    proc = up(tmp_path, f"""
services:
  sink:
    command: [python, -c, "{TOKEN_SERVICE}", sink, "0.5"]
    healthcheck: {{interval: 100ms, start_period: 10s}}
    stop_grace_period: 5s
  source:
    command: [python, -c, "{STUBBORN}", "{stubborn_file}"]
    depends_on: {{sink: {{condition: service_healthy}}}}
    stop_grace_period: 300ms
""", bus_config)
    try:
        assert wait_for(lambda: stubborn_file.exists() and stubborn_file.read_text(), 25), "dependent never started"
        # ... told to see that token itself before it publishes (runtime/service.py)
        assert stubborn_file.read_text() == "up, awaiting sink"
        env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port))
        ps = subprocess.run([sys.executable, "-m", "pipelines.cli", "ps", "--json"], capture_output=True,
                            text=True, env=env, cwd=ROOT, timeout=30)
        assert [json.loads(line)["service"] for line in ps.stdout.splitlines()] == ["sink"], ps.stdout + ps.stderr
    finally:
        out = stop(proc)
    lines = out.splitlines()
    idx = lambda needle: next(i for i, l in enumerate(lines) if needle in l)  # noqa: E731
    # the dependent started only once the dependency's liveliness token was alive
    assert idx("| token sink") < idx("source started")
    assert idx("sink healthy") < idx("source started")
    # stop in reverse order: the source first (it ignores SIGTERM: SIGKILL after its grace)
    assert idx("stopping source") < idx("stopping sink")
    assert "source did not stop within 0.3s: SIGKILL" in out
    assert "sink stopped (exited with code 0)" in out
    assert proc.returncode == 0, out


def test_unknown_service_module_refused_when_due(tmp_path, bus_config):
    proc = up(tmp_path, """
services:
  ok:
    command: [python, -c, "print('ok ran')"]
  not_yet:
    command: gesturebot service no_such_service_yet
  after:
    command: [python, -c, "print('should not run')"]
    depends_on: [not_yet]
""", bus_config)
    out, _ = proc.communicate(timeout=30)
    assert re.search(r"^ok +\| ok ran$", out, re.M), out
    assert "not_yet refused: no service module 'no_such_service_yet'" in out
    assert "after not started" in out and "should not run" not in out
    assert proc.returncode == 1


def test_await_health_sees_a_token_declared_in_another_session(bus_config):
    from runtime.bus import Bus

    with Bus(bus_config) as declarer, Bus(bus_config) as waiter:
        assert waiter.await_health(["sink"], 0.3) == ["sink"]
        declarer.declare_health("sink")
        assert waiter.await_health(["sink"], 10) == []
        assert waiter.await_health([], 0) == []
