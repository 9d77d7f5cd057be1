"""The process supervisor behind ``gesturebot up``: one process (and process group) per service.

* Start order follows ``depends_on``: a service starts once every required dependency has met its
  condition (started; healthy = its liveliness token is alive; completed successfully).
* Output is line-buffered and prefixed with the service name, like ``docker compose up``
  (colours only on a TTY).
* Restart policy: ``no`` / ``on-failure`` / ``always`` (never after exit code 2: the service
  refused its configuration and would again), with exponential backoff from
  ``restart_policy.delay`` (x ``backoff_factor`` per consecutive failure, capped at
  ``backoff_max``) and ``max_attempts`` consecutive restarts; a run longer than ``window`` resets both.
* Health: a liveliness subscriber on ``@<ns>/health/*`` tracks tokens as they come and go; a
  service whose token is not alive ``start_period`` after it started, or is gone for ``retries``
  intervals, is reported unhealthy.
* SIGINT / SIGTERM stop everything in reverse dependency order: SIGTERM to the process group,
  then SIGKILL after ``stop_grace_period``. A second Ctrl-C kills at once.
* ``gesturebot`` (and ``python``) in a command resolve to this interpreter, so the venv is used;
  a ``gesturebot service NAME`` whose NAME is not in the catalog is refused when it is due to start.
* Every service gets ``GB_AWAIT_HEALTHY``: the tokens of its running ``service_healthy``
  dependencies, which it waits to see in its own session before it publishes (runtime/service.py).
* Every service gets ``GB_RUN_ID`` (one per runner, the same across restarts; kept when the
  environment already has one): what a service keeps across its own restarts (runtime/run_state.py:
  the executor's journal, the simulator's snapshot) lives under that run's directory, which the
  runner removes when it has created it and everything has stopped.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Optional

from runtime.run_state import RUN_ID_ENV, state_root
from runtime.service import AWAIT_HEALTHY_ENV

from .compose import Compose, Service, service_invocation

CONFIG_ERROR = 2  # exit code of a service that refuses its configuration
COLORS = ["36", "33", "32", "35", "34", "96", "93", "92", "95", "94"]


@dataclass
class Proc:
    """The runner's view of one service."""

    spec: Service
    popen: Optional[subprocess.Popen] = None
    state: str = "waiting"          # waiting | running | backoff | exited | failed | skipped | stopped
    started_at: float = 0.0
    exit_at: float = 0.0
    returncode: Optional[int] = None
    attempts: int = 0               # consecutive restarts
    restarts: int = 0               # all restarts
    restart_at: float = 0.0
    healthy: bool = False
    unhealthy_since: Optional[float] = None
    reported_unhealthy: bool = False
    reader: Optional[threading.Thread] = None
    pids: list[int] = field(default_factory=list)

    @property
    def pid(self) -> Optional[int]:
        return self.popen.pid if self.popen else None


def resolve_command(argv: list[str]) -> list[str]:
    """``gesturebot ...`` -> this interpreter's CLI module; ``python ...`` -> this interpreter."""
    head = Path(argv[0]).name
    if head == "gesturebot":
        return [sys.executable, "-m", "pipelines.cli", *argv[1:]]
    if head in ("python", "python3"):
        return [sys.executable, *argv[1:]]
    return list(argv)


def refuse_reason(spec: Service) -> Optional[str]:
    """Why a service cannot start now (an unknown catalog service), or None."""
    inv = service_invocation(spec.command)
    if inv is None:
        return None
    from .catalog import service_names

    name = inv[0]
    if name not in service_names():
        return f"no service module {name!r} (services/{name}/node.py); known: {', '.join(service_names()) or 'none'}"
    return None


class Runner:
    """Supervise the ``names`` services of ``compose`` until stopped or all have exited for good."""

    def __init__(self, compose: Compose, names: list[str], out: IO[str] | None = None,
                 color: Optional[bool] = None, bus_cfg=None, env: Optional[dict] = None,
                 poll: float = 0.02) -> None:
        self.compose = compose
        self.names = names
        self.procs = {n: Proc(compose.services[n]) for n in names}
        self.out = out or sys.stdout
        self.color = self.out.isatty() if color is None else color
        self.width = max((len(n) for n in names), default=8)
        self.env = dict(os.environ if env is None else env)
        self.own_run_id = not self.env.get(RUN_ID_ENV)
        if self.own_run_id:
            self.env[RUN_ID_ENV] = f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}-{id(self) & 0xffff:04x}"
        self.poll = poll
        self.stop_requested = threading.Event()
        self.force = False
        self._lock = threading.Lock()
        self._alive: set[str] = set()
        self._bus = None
        self._bus_cfg = bus_cfg
        self._liveliness_sub = None

    # ------------------------------------------------------------------ output

    def say(self, name: str, line: str) -> None:
        prefix = f"{name:<{self.width}} | "
        if self.color:
            code = COLORS[self.names.index(name) % len(COLORS)] if name in self.names else "0"
            prefix = f"\033[{code}m{prefix}\033[0m"
        with self._lock:
            self.out.write(prefix + line.rstrip("\n") + "\n")
            self.out.flush()

    def note(self, line: str) -> None:
        self._raw(f"\033[1m[gesturebot]\033[0m {line}" if self.color else f"[gesturebot] {line}")

    def _raw(self, line: str) -> None:
        with self._lock:
            self.out.write(line + "\n")
            self.out.flush()

    def _pump(self, name: str, stream: IO[bytes]) -> None:
        for raw in iter(stream.readline, b""):
            self.say(name, raw.decode(errors="replace"))
        stream.close()

    # ------------------------------------------------------------------ health

    def _open_health(self) -> None:
        needs = any(p.spec.healthcheck or "service_healthy" in p.spec.depends_on.values()
                    for p in self.procs.values())
        if not needs:
            return
        import zenoh

        from runtime.bus import Bus
        from runtime.config import load_bus_config
        from schemas.keys import health_key

        cfg = self._bus_cfg or load_bus_config(
            namespace=self.env.get("GB_NAMESPACE"),
            port=int(self.env["GB_PORT"]) if "GB_PORT" in self.env else None)
        self._bus = Bus(cfg)
        prefix = health_key("", cfg.namespace)

        def on_token(sample) -> None:
            name = str(sample.key_expr)[len(prefix):]
            with self._lock:
                if sample.kind == zenoh.SampleKind.PUT:
                    self._alive.add(name)
                else:
                    self._alive.discard(name)

        self._liveliness_sub = self._bus.session.liveliness().declare_subscriber(
            prefix + "*", on_token, history=True)

    def token_alive(self, token: str) -> bool:
        with self._lock:
            return token in self._alive

    def _check_health(self, p: Proc, now: float) -> None:
        hc = p.spec.healthcheck
        if hc is None or p.state != "running":
            return
        alive = self.token_alive(hc.token)
        if alive:
            if not p.healthy:
                self.note(f"{p.spec.name} healthy ({now - p.started_at:.2f}s after start)")
            p.healthy, p.unhealthy_since, p.reported_unhealthy = True, None, False
            return
        if p.healthy:
            p.healthy = False
            p.unhealthy_since = now
        if p.unhealthy_since is None:
            p.unhealthy_since = p.started_at + hc.start_period
        if not p.reported_unhealthy and now >= p.unhealthy_since + hc.interval * hc.retries \
                and now >= p.started_at + hc.start_period:
            p.reported_unhealthy = True
            self.note(f"{p.spec.name} unhealthy: no liveliness token {hc.token!r}")

    # ------------------------------------------------------------------ start / restart

    def _dependency_state(self, p: Proc) -> str:
        """ready | wait | failed"""
        for dep, cond in p.spec.depends_on.items():
            d = self.procs.get(dep)
            if d is None:
                if dep in p.spec.optional_deps:
                    continue
                return "failed"
            if d.state in ("failed", "skipped"):
                if dep in p.spec.optional_deps:
                    continue
                return "failed"
            if cond == "service_completed_successfully":
                if d.state == "exited" and d.returncode == 0:
                    continue
                if d.state == "exited":
                    return "failed"
                return "wait"
            if not d.pids:
                return "wait"  # not started yet
            if cond == "service_healthy":
                token = d.spec.healthcheck.token if d.spec.healthcheck else dep
                if d.state == "running" and self.token_alive(token):
                    continue
                if d.reported_unhealthy:
                    return "failed"
                return "wait"
        return "ready"

    def _healthy_dependencies(self, p: Proc) -> list[str]:
        """Health tokens of the running ``service_healthy`` dependencies: the runner saw them, but
        the new service must see them too before it publishes, or its first messages may miss
        their subscribers (on a peer mesh each session learns of the others' subscriptions on its
        own; the recorder then lacks what a consumer got)."""
        tokens = []
        for dep, cond in p.spec.depends_on.items():
            d = self.procs.get(dep)
            if cond == "service_healthy" and d is not None and d.state == "running":
                tokens.append(d.spec.healthcheck.token if d.spec.healthcheck else dep)
        return tokens

    def _spawn(self, p: Proc) -> None:
        spec = p.spec
        reason = refuse_reason(spec)
        if reason:
            p.state = "failed"
            self.note(f"{spec.name} refused: {reason}")
            return
        env = dict(self.env)
        env.update(spec.environment)
        env.setdefault("PYTHONUNBUFFERED", "1")
        env["GB_SERVICE"] = spec.name
        env[AWAIT_HEALTHY_ENV] = ",".join(self._healthy_dependencies(p))
        if self.compose.path:
            env["GB_COMPOSE_FILE"] = str(self.compose.path)
        if self._bus is not None:
            env.setdefault("GB_NAMESPACE", self._bus.namespace)
            env.setdefault("GB_PORT", str(self._bus.cfg.port))
        base = self.compose.path.parent if self.compose.path else Path.cwd()
        cwd = (base / spec.working_dir) if spec.working_dir else None
        argv = resolve_command(spec.command)
        try:
            popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, env=env, cwd=cwd, start_new_session=True)
        except OSError as exc:
            p.state = "failed"
            self.note(f"{spec.name} cannot start {argv[0]!r}: {exc}")
            return
        p.popen, p.state, p.started_at = popen, "running", time.monotonic()
        p.healthy, p.unhealthy_since, p.reported_unhealthy = False, None, False
        p.returncode = None
        p.pids.append(popen.pid)
        p.reader = threading.Thread(target=self._pump, args=(spec.name, popen.stdout), daemon=True)
        p.reader.start()
        self.note(f"{spec.name} started (pid {popen.pid})" + (f", restart #{p.restarts}" if p.restarts else ""))

    def _on_exit(self, p: Proc, now: float) -> None:
        rc = p.popen.returncode
        p.returncode, p.exit_at, p.healthy = rc, now, False
        if p.reader:
            p.reader.join(timeout=1.0)
        how = f"killed by {signal.Signals(-rc).name}" if rc < 0 else f"exited with code {rc}"
        if self.stop_requested.is_set():
            p.state = "stopped"
            self.note(f"{p.spec.name} stopped ({how})")
            return
        spec = p.spec
        wants = spec.restart == "always" or (spec.restart == "on-failure" and rc != 0)
        if rc == CONFIG_ERROR:
            # a service refusing its configuration (runtime.service.main, argparse) would only
            # refuse again: no restart, whatever the policy
            wants = False
            how += " (refused its configuration: not restarted)"
        if now - p.started_at >= spec.restart_window:
            p.attempts = 0
        if wants and (spec.max_attempts is None or p.attempts < spec.max_attempts):
            delay = min(spec.restart_delay * self.compose.backoff_factor ** p.attempts, self.compose.backoff_max)
            p.attempts += 1
            p.restarts += 1
            p.state, p.restart_at = "backoff", now + delay
            self.note(f"{spec.name} {how}; restarting in {delay:.2f}s (attempt {p.attempts}"
                      + (f"/{spec.max_attempts})" if spec.max_attempts is not None else ")"))
        else:
            p.state = "exited" if rc == 0 or (not wants and rc != CONFIG_ERROR) else "failed"
            extra = " (gave up after max_attempts)" if wants else ""
            self.note(f"{spec.name} {how}{extra}")

    def step(self) -> None:
        """One supervision pass: reap, restart, start what is ready, check health."""
        now = time.monotonic()
        for n in self.names:
            p = self.procs[n]
            if p.state == "running" and p.popen.poll() is not None:
                self._on_exit(p, now)
            if self.stop_requested.is_set():
                continue
            if p.state == "backoff" and now >= p.restart_at:
                self._spawn(p)
            elif p.state == "waiting":
                dep = self._dependency_state(p)
                if dep == "ready":
                    self._spawn(p)
                elif dep == "failed":
                    p.state = "skipped"
                    self.note(f"{n} not started: a required dependency failed")
            self._check_health(p, now)

    def finished(self) -> bool:
        return all(p.state in ("exited", "failed", "skipped", "stopped") for p in self.procs.values())

    # ------------------------------------------------------------------ stop

    def _signal(self, p: Proc, sig: int) -> None:
        try:
            os.killpg(p.popen.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def stop_all(self) -> None:
        """Reverse start order: SIGTERM the group, wait the grace period, then SIGKILL."""
        self.stop_requested.set()
        order = [n for n in reversed(self.compose.order) if n in self.procs]
        for n in order:
            p = self.procs[n]
            if p.popen is None or p.popen.poll() is not None:
                if p.state in ("waiting", "backoff"):
                    p.state = "stopped"
                if p.popen is not None and p.state == "running":
                    self._on_exit(p, time.monotonic())
                continue
            self.note(f"stopping {n}")
            self._signal(p, signal.SIGTERM)
            deadline = time.monotonic() + p.spec.stop_grace_period
            while p.popen.poll() is None and time.monotonic() < deadline and not self.force:
                time.sleep(0.01)
            if p.popen.poll() is None:
                self.note(f"{n}: second interrupt: SIGKILL" if self.force else
                          f"{n} did not stop within {p.spec.stop_grace_period:g}s: SIGKILL")
                self._signal(p, signal.SIGKILL)
                p.popen.wait()
            self._signal(p, signal.SIGKILL)  # anything it left behind in its group
            self._on_exit(p, time.monotonic())

    def close(self) -> None:
        if self._liveliness_sub is not None:
            try:
                self._liveliness_sub.undeclare()
            except Exception:  # session already gone
                pass
        if self._bus is not None:
            self._bus.close()
            self._bus = None

    # ------------------------------------------------------------------ main loop

    def run(self, install_signals: bool = True) -> int:
        """Supervise until a signal or until every service has exited for good; the exit code is 0
        when nothing failed."""
        if install_signals and threading.current_thread() is threading.main_thread():
            def on_signal(signum, _frame):
                if self.stop_requested.is_set():  # a second Ctrl-C: no more grace
                    self.force = True
                self.stop_requested.set()

            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, on_signal)
        try:
            self._open_health()
            while not self.stop_requested.is_set():
                self.step()
                if self.finished():
                    break
                time.sleep(self.poll)
        finally:
            self.stop_all()
            self.close()
            if self.own_run_id:
                shutil.rmtree(state_root(self.env) / self.env[RUN_ID_ENV], ignore_errors=True)
        failed = [n for n, p in self.procs.items() if p.state in ("failed", "skipped")]
        bad_exit = [n for n, p in self.procs.items()
                    if p.state == "exited" and p.returncode not in (0, None)]
        return 1 if failed or bad_exit else 0
