"""The compose file: a typed, validated model of ``compose.yaml`` using Docker Compose's field names.

Supported (everything else is refused, naming the field, before anything starts)::

    name: gesturebot                 # optional, informational
    x-gesturebot:                    # project extension (any other top-level x-* key is ignored)
      backoff_factor: 2              # restart delay multiplier per consecutive failure
      backoff_max: 10s               # restart delay cap
    services:
      <name>:
        command: gesturebot service <name> --set k=v    # string (split like a shell) or list
        environment: {KEY: value}    # or ["KEY=value", "KEY"] (bare KEY: copied from the runner's env)
        working_dir: .               # relative to the compose file
        depends_on: [other]          # or {other: {condition: service_started|service_healthy|
                                     #     service_completed_successfully, required: true}}
        restart: "no"                # no | on-failure | always  (on-failure:N caps attempts at N)
        deploy:
          restart_policy:            # Compose's swarm names, honoured by the runner
            condition: on-failure    # none | on-failure | any   (agrees with restart, or replaces it)
            delay: 100ms             # first restart delay; doubles (backoff_factor) per failure
            max_attempts: 5          # give up after this many restarts in a row (default unlimited)
            window: 10s              # a run this long resets the backoff and the attempt count
        healthcheck:                 # liveliness-based: healthy while @<ns>/health/<token> is alive
          test: [LIVELINESS, <token>]   # optional; the token defaults to the service name
          interval: 1s
          timeout: 1s
          retries: 3
          start_period: 10s
          disable: false
        stop_grace_period: 10s       # SIGTERM, then SIGKILL after this long
        profiles: [record]           # started only when a profile is active or the service is named
        x-gesturebot:                # project extension (Docker Compose ignores it)
          not_in_profiles: [camera]  # not started while one of these profiles is active (another
                                     # service takes its place: the camera for the simulated operator)
        x-...: anything              # other extensions are ignored

Durations are Compose durations: ``1m30s``, ``500ms``, ``2.5s``, ``1h``; a bare number is seconds.
"""
from __future__ import annotations

import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

import msgspec
import yaml

from schemas.yamlio import safe_load

RESTART_MODES = ("no", "on-failure", "always")
CONDITIONS = ("service_started", "service_healthy", "service_completed_successfully")
POLICY_CONDITIONS = {"none": "no", "on-failure": "on-failure", "any": "always"}
_SERVICE_NAME_RE = re.compile(r"^[a-zA-Z0-9][a-zA-Z0-9_.\-]*$")
_DURATION_RE = re.compile(r"(\d+(?:\.\d*)?|\.\d+)(us|ms|s|m|h)")
_UNITS = {"us": 1e-6, "ms": 1e-3, "s": 1.0, "m": 60.0, "h": 3600.0}

Scalar = Union[str, int, float, bool, None]
Duration = Union[str, int, float]


class ComposeError(ValueError):
    """A compose file that cannot be run; the message starts with the offending field's path."""


# ----------------------------------------------------------------------------- raw (file) model


class _Strict(msgspec.Struct, forbid_unknown_fields=True, kw_only=True):
    pass


class RawDependency(_Strict):
    condition: str = "service_started"
    required: bool = True


class RawRestartPolicy(_Strict):
    condition: Optional[str] = None
    delay: Optional[Duration] = None
    max_attempts: Optional[int] = None
    window: Optional[Duration] = None


class RawDeploy(_Strict):
    restart_policy: Optional[RawRestartPolicy] = None


class RawHealthcheck(_Strict):
    test: Union[str, list[str], None] = None
    interval: Duration = "1s"
    timeout: Duration = "1s"
    retries: int = 3
    start_period: Duration = "10s"
    disable: bool = False


class RawService(_Strict):
    command: Union[str, list[str]]
    environment: Union[dict[str, Scalar], list[str]] = {}
    working_dir: Optional[str] = None
    depends_on: Union[list[str], dict[str, Any]] = []
    restart: Union[str, bool] = "no"  # YAML reads a bare `no` as False
    deploy: Optional[RawDeploy] = None
    healthcheck: Optional[RawHealthcheck] = None
    stop_grace_period: Duration = "10s"
    profiles: list[str] = []


class RawExtension(_Strict):
    backoff_factor: float = 2.0
    backoff_max: Duration = "10s"


class RawServiceExtension(_Strict):
    not_in_profiles: list[str] = []


# ----------------------------------------------------------------------------- resolved model


@dataclass
class Healthcheck:
    token: str
    interval: float
    timeout: float
    retries: int
    start_period: float


@dataclass
class Service:
    """One service, resolved: argv, environment, times in seconds, restart policy, health."""

    name: str
    command: list[str]
    environment: dict[str, str]
    working_dir: Optional[str]
    depends_on: dict[str, str]              # dependency -> condition (required ones and optional ones)
    optional_deps: set[str]
    restart: str                            # no | on-failure | always
    max_attempts: Optional[int]
    restart_delay: float
    restart_window: float
    healthcheck: Optional[Healthcheck]
    stop_grace_period: float
    profiles: list[str]
    not_in_profiles: list[str] = field(default_factory=list)

    def active(self, profiles: set[str]) -> bool:
        """Started by ``up`` with these profiles (and no service named)."""
        return (not self.profiles or bool(profiles & set(self.profiles))) and not profiles & set(self.not_in_profiles)


@dataclass
class Compose:
    services: dict[str, Service]
    path: Optional[Path] = None
    text: str = ""
    name: str = "gesturebot"
    backoff_factor: float = 2.0
    backoff_max: float = 10.0
    order: list[str] = field(default_factory=list)  # a topological order: dependencies first

    def select(self, names: list[str] | None = None, profiles: list[str] | None = None) -> list[str]:
        """Services to start, in start order: the named ones (any profile) or every service
        without profiles or with an active one, plus everything they require."""
        profiles = set(profiles or [])
        for n in names or []:
            if n not in self.services:
                raise ComposeError(f"no service {n!r} in {self.path or 'the compose file'}; "
                                   f"known: {', '.join(self.services)}")
        if names:
            wanted = list(names)
        else:
            wanted = [n for n, s in self.services.items() if s.active(profiles)]
        chosen: set[str] = set()

        def add(n: str) -> None:
            if n in chosen:
                return
            chosen.add(n)
            for dep in self.services[n].depends_on:
                if dep in self.services[n].optional_deps:
                    continue
                if profiles & set(self.services[dep].not_in_profiles):
                    raise ComposeError(f"services.{n}.depends_on: {dep!r} is required but is off in profile(s) "
                                       f"{', '.join(sorted(profiles & set(self.services[dep].not_in_profiles)))}")
                add(dep)

        for n in wanted:
            add(n)
        return [n for n in self.order if n in chosen]

    def apply_sets(self, names: list[str], pairs: list[str]) -> None:
        """``up --set [SERVICE.]KEY=VALUE``: appended as ``--set KEY=VALUE`` to the command of the
        selected SERVICE, or, without SERVICE, of the one selected service whose settings have KEY
        (refused when none or several have it, naming them)."""
        from pipelines.engines.catalog import load_service

        def settings_of(n: str) -> set[str]:
            inv = service_invocation(self.services[n].command)
            if inv is None:
                return set()
            try:
                return set(load_service(inv[0])[1].__struct_fields__)
            except KeyError:
                return set()

        for pair in pairs:
            dotted = pair.split("=", 1)[0]
            if "=" not in pair or not dotted:
                raise ComposeError(f"--set {pair!r}: expected [SERVICE.]KEY=VALUE")
            head, _, rest = dotted.partition(".")
            if head in names and rest:
                target, setting = head, pair[len(head) + 1:]
            else:
                having = [n for n in names if head in settings_of(n)]
                if len(having) != 1:
                    raise ComposeError(f"--set {pair!r}: {'no' if not having else 'more than one'} selected service "
                                       f"has setting {head!r}{': ' + ', '.join(having) if having else ''}; "
                                       f"write SERVICE.{dotted}")
                target, setting = having[0], pair
            self.services[target].command = self.services[target].command + ["--set", setting]


# ----------------------------------------------------------------------------- parsing


def parse_duration(value: Duration, where: str) -> float:
    """Seconds from a Compose duration (``1m30s``, ``500ms``) or a bare number of seconds."""
    if isinstance(value, bool):
        raise ComposeError(f"{where}: expected a duration like 10s or 500ms, got {value!r}")
    if isinstance(value, (int, float)):
        seconds = float(value)
    else:
        text = value.strip()
        pos, seconds = 0, 0.0
        for m in _DURATION_RE.finditer(text):
            if m.start() != pos:
                break
            seconds += float(m.group(1)) * _UNITS[m.group(2)]
            pos = m.end()
        if pos != len(text) or not text:
            try:
                seconds = float(text)
            except ValueError:
                raise ComposeError(f"{where}: expected a duration like 10s, 1m30s or 500ms, got {value!r}") from None
    if seconds < 0:
        raise ComposeError(f"{where}: a duration cannot be negative, got {value!r}")
    return seconds


def _convert(data: Any, cls: type, where: str):
    """msgspec.convert with the error rewritten to start with ``where`` (a dotted field path)."""
    try:
        return msgspec.convert(data, cls)
    except msgspec.ValidationError as exc:
        msg = str(exc)
        m = re.match(r"^(.*?)(?: - at `\$(.*)`)?$", msg, re.S)
        text, path = (m.group(1), m.group(2) or "") if m else (msg, "")
        unknown = re.match(r"Object contains unknown field `(.*)`", text)
        if unknown:
            path, text = f"{path}.{unknown.group(1)}", "unknown field (not a supported Compose field)"
        elif text.startswith("Object missing required field"):
            missing = re.search(r"`(.*)`", text)
            path, text = f"{path}.{missing.group(1) if missing else ''}", "required field is missing"
        raise ComposeError(f"{where}{path.replace('[...]', '')}: {text[0].lower() + text[1:]}") from None


def _strip_extensions(data: dict) -> dict:
    return {k: v for k, v in data.items() if not (isinstance(k, str) and k.startswith("x-"))}


def _one_of(value: str, allowed, where: str) -> str:
    if value not in allowed:
        raise ComposeError(f"{where}: expected one of {', '.join(allowed)}, got {value!r}")
    return value


def _command(raw: Union[str, list[str]], where: str) -> list[str]:
    if isinstance(raw, str):
        try:
            argv = shlex.split(raw)
        except ValueError as exc:
            raise ComposeError(f"{where}: cannot split the command: {exc}") from None
    else:
        argv = list(raw)
    if not argv:
        raise ComposeError(f"{where}: the command is empty")
    return argv


def _environment(raw: Union[dict, list], where: str) -> dict[str, str]:
    import os

    env: dict[str, str] = {}
    if isinstance(raw, dict):
        for k, v in raw.items():
            if v is None:
                if k in os.environ:
                    env[k] = os.environ[k]
            elif isinstance(v, bool):
                env[k] = "true" if v else "false"
            else:
                env[k] = str(v)
        return env
    for i, item in enumerate(raw):
        k, eq, v = item.partition("=")
        if not k:
            raise ComposeError(f"{where}[{i}]: expected KEY=value or KEY, got {item!r}")
        if eq:
            env[k] = v
        elif k in os.environ:
            env[k] = os.environ[k]
    return env


def _depends(raw: Union[list, dict], where: str) -> tuple[dict[str, str], set[str]]:
    if isinstance(raw, list):
        return {name: "service_started" for name in raw}, set()
    deps, optional = {}, set()
    for name, spec in raw.items():
        at = f"{where}.{name}"
        if spec is None:
            spec = {}
        dep = _convert(spec, RawDependency, at)
        deps[name] = _one_of(dep.condition, CONDITIONS, f"{at}.condition")
        if not dep.required:
            optional.add(name)
    return deps, optional


def _restart(raw: RawService, explicit: bool, where: str) -> tuple[str, Optional[int], float, float]:
    """(mode, max_attempts, delay, window) from ``restart`` and ``deploy.restart_policy``."""
    value = raw.restart
    if value is False:
        value = "no"
    if value is True:
        value = "always"
    mode, max_attempts = value, None
    if isinstance(value, str) and value.startswith("on-failure:"):
        count = value.split(":", 1)[1]
        if not count.isdigit():
            raise ComposeError(f"{where}.restart: on-failure:N needs a whole number, got {value!r}")
        mode, max_attempts = "on-failure", int(count)
    _one_of(mode, RESTART_MODES, f"{where}.restart")
    delay, window = 0.1, 10.0
    policy = raw.deploy.restart_policy if raw.deploy else None
    if policy is not None:
        at = f"{where}.deploy.restart_policy"
        if policy.condition is not None:
            cond = POLICY_CONDITIONS[_one_of(policy.condition, tuple(POLICY_CONDITIONS), f"{at}.condition")]
            if explicit and cond != mode:
                raise ComposeError(f"{at}.condition: {policy.condition!r} contradicts restart: {mode}")
            mode = cond
        if policy.max_attempts is not None:
            if policy.max_attempts < 0:
                raise ComposeError(f"{at}.max_attempts: must be >= 0, got {policy.max_attempts}")
            max_attempts = policy.max_attempts
        if policy.delay is not None:
            delay = parse_duration(policy.delay, f"{at}.delay")
        if policy.window is not None:
            window = parse_duration(policy.window, f"{at}.window")
    return mode, max_attempts, delay, window


def _healthcheck(raw: Optional[RawHealthcheck], name: str, where: str) -> Optional[Healthcheck]:
    if raw is None or raw.disable:
        return None
    token = name
    test = raw.test
    if test is not None:
        parts = shlex.split(test) if isinstance(test, str) else list(test)
        if not parts or parts[0] not in ("LIVELINESS", "NONE") or len(parts) > 2:
            raise ComposeError(f"{where}.test: expected [LIVELINESS] or [LIVELINESS, <token>] "
                               f"(health is the service's liveliness token), got {test!r}")
        if parts[0] == "NONE":
            return None
        if len(parts) == 2:
            token = parts[1]
    if raw.retries < 1:
        raise ComposeError(f"{where}.retries: must be >= 1, got {raw.retries}")
    return Healthcheck(
        token=token,
        interval=parse_duration(raw.interval, f"{where}.interval"),
        timeout=parse_duration(raw.timeout, f"{where}.timeout"),
        retries=raw.retries,
        start_period=parse_duration(raw.start_period, f"{where}.start_period"),
    )


def _service(name: str, data: Any) -> Service:
    where = f"services.{name}"
    if not isinstance(name, str) or not _SERVICE_NAME_RE.match(name):
        raise ComposeError(f"{where}: a service name is letters, digits, '_', '.', '-'")
    if not isinstance(data, dict):
        raise ComposeError(f"{where}: expected a mapping, got {type(data).__name__}")
    raw = _convert(_strip_extensions(data), RawService, where)
    ext = _convert(data.get("x-gesturebot") or {}, RawServiceExtension, f"{where}.x-gesturebot")
    deps, optional = _depends(raw.depends_on, f"{where}.depends_on")
    mode, max_attempts, delay, window = _restart(raw, "restart" in data, where)
    return Service(
        name=name,
        command=_command(raw.command, f"{where}.command"),
        environment=_environment(raw.environment, f"{where}.environment"),
        working_dir=raw.working_dir,
        depends_on=deps,
        optional_deps=optional,
        restart=mode,
        max_attempts=max_attempts,
        restart_delay=delay,
        restart_window=window,
        healthcheck=_healthcheck(raw.healthcheck, name, f"{where}.healthcheck"),
        stop_grace_period=parse_duration(raw.stop_grace_period, f"{where}.stop_grace_period"),
        profiles=list(raw.profiles),
        not_in_profiles=list(ext.not_in_profiles),
    )


def _order(services: dict[str, Service]) -> list[str]:
    """Dependencies first (file order otherwise); refuses unknown targets and cycles."""
    for s in services.values():
        for dep in s.depends_on:
            if dep not in services and dep not in s.optional_deps:
                raise ComposeError(f"services.{s.name}.depends_on: unknown service {dep!r}; "
                                   f"known: {', '.join(services)}")
            if dep == s.name:
                raise ComposeError(f"services.{s.name}.depends_on: a service cannot depend on itself")
    order: list[str] = []
    state: dict[str, int] = {}  # 1 visiting, 2 done

    def visit(n: str, path: list[str]) -> None:
        if state.get(n) == 2:
            return
        if state.get(n) == 1:
            cycle = path[path.index(n):] + [n]
            raise ComposeError(f"services.{cycle[0]}.depends_on: dependency cycle {' -> '.join(cycle)}")
        state[n] = 1
        for dep in services[n].depends_on:
            if dep in services:
                visit(dep, path + [n])
        state[n] = 2
        order.append(n)

    for n in services:
        visit(n, [])
    return order


def parse(data: Any, path: Optional[Path] = None, text: str = "") -> Compose:
    """A validated Compose from plain data; ComposeError names the offending field."""
    if not isinstance(data, dict):
        raise ComposeError(f"(top level): expected a mapping, got {type(data).__name__}")
    ext = _convert(data.get("x-gesturebot") or {}, RawExtension, "x-gesturebot")
    top = _strip_extensions(data)
    for k in top:
        if k not in ("services", "name", "version"):
            raise ComposeError(f"{k}: unknown field (gesturebot's compose supports name, services, x-*)")
    raw_services = top.get("services")
    if not isinstance(raw_services, dict) or not raw_services:
        raise ComposeError("services: expected a mapping of at least one service")
    services = {name: _service(name, spec) for name, spec in raw_services.items()}
    name = top.get("name") or "gesturebot"
    if not isinstance(name, str):
        raise ComposeError(f"name: expected a string, got {name!r}")
    return Compose(
        services=services, path=path, text=text, name=name,
        backoff_factor=ext.backoff_factor,
        backoff_max=parse_duration(ext.backoff_max, "x-gesturebot.backoff_max"),
        order=_order(services),
    )


def load(path: str | Path) -> Compose:
    """Read and validate a compose file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ComposeError(f"{path}: {exc.strerror or exc}") from None
    try:
        data = safe_load(text)
    except yaml.YAMLError as exc:
        raise ComposeError(f"{path}: not valid YAML: {exc}") from None
    return parse(data, path=path.resolve(), text=text)


def loads(text: str) -> Compose:
    try:
        data = safe_load(text)
    except yaml.YAMLError as exc:
        raise ComposeError(f"(text): not valid YAML: {exc}") from None
    return parse(data, text=text)


def service_invocation(argv: list[str]) -> Optional[tuple[str, list[str]]]:
    """``(NAME, [options])`` when a command runs a catalog service: ``gesturebot service NAME ...``
    or ``python -m services.NAME ...``; None for any other command."""
    if len(argv) >= 3 and Path(argv[0]).name == "gesturebot" and argv[1] == "service":
        return argv[2], argv[3:]
    if len(argv) >= 3 and Path(argv[0]).name.startswith("python") and argv[1] == "-m" \
            and argv[2].startswith("services.") and argv[2].count(".") == 1:
        return argv[2].split(".", 1)[1], argv[3:]
    return None


def default_path() -> Path:
    """compose.yaml in the current folder, else the project's own."""
    here = Path("compose.yaml")
    return here if here.exists() else Path(__file__).resolve().parents[2] / "compose.yaml"
