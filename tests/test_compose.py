"""The compose model: Compose field names, validation that names the offending field, order."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pipelines.engines.compose import ComposeError, load, loads, parse_duration, service_invocation

ROOT = Path(__file__).resolve().parent.parent


def refused(text: str) -> str:
    with pytest.raises(ComposeError) as err:
        loads(text)
    return str(err.value)


def test_project_compose_file_is_valid_and_ordered():
    c = load(ROOT / "compose.yaml")
    order = c.order
    assert order.index("static_classifier") < order.index("intent_fuser") < order.index("hand_source")
    assert "recorder" not in c.select()
    assert c.select(profiles=["record"])[0] == "recorder"
    assert c.select(["recorder"]) == ["recorder"]
    for name in ("hand_source", "static_classifier", "swipe_detector", "sim_robot", "pose_source",
                 "intent_fuser", "bt_executor", "recorder"):
        assert service_invocation(c.services[name].command)[0] == name


def test_camera_profile_replaces_the_simulated_operator_and_adds_the_viewer():
    c = load(ROOT / "compose.yaml")
    default, camera = c.select(), c.select(profiles=["camera"])
    assert "hand_source" in default and "hand_camera" not in default and "viewer" not in default
    assert "hand_source" not in camera and {"hand_camera", "viewer", "sim_robot", "bt_executor"} <= set(camera)
    assert camera.index("viewer") < camera.index("hand_camera") < camera.index("sim_robot")
    assert c.services["hand_camera"].healthcheck.token == "hand_source"
    assert "loop=true" in c.services["hand_source"].command     # the default keeps performing until stopped


def test_up_settings_go_to_the_service_that_has_them():
    c = load(ROOT / "compose.yaml")
    names = c.select(profiles=["camera"])
    c.apply_sets(names, ["path=clip.mp4", "viewer.web_port=9191", "hand_camera.hfov_deg=70"])
    assert c.services["hand_camera"].command[-4:] == ["--set", "path=clip.mp4", "--set", "hfov_deg=70"]
    assert c.services["viewer"].command[-2:] == ["--set", "web_port=9191"]
    for bad, why in (["nonsense=1"], "no selected service"), (["seed=1"], "more than one"):
        with pytest.raises(ComposeError, match=why):
            c.apply_sets(names, bad)


def test_a_required_dependency_off_in_a_profile_is_refused():
    c = loads("""
services:
  a: {command: "true", x-gesturebot: {not_in_profiles: [p]}}
  b: {command: "true", depends_on: [a]}
""")
    assert c.select() == ["a", "b"]
    with pytest.raises(ComposeError, match="off in profile"):
        c.select(profiles=["p"])


def test_fields_resolve():
    c = loads("""
x-gesturebot: {backoff_factor: 3, backoff_max: 2s}
services:
  a:
    command: gesturebot service a --set "x=1 2"
    environment: [FOO=bar, "EMPTY="]
    restart: no
    stop_grace_period: 1m30s
    healthcheck: {test: [LIVELINESS, tok], interval: 250ms, retries: 2, start_period: 1s}
    x-note: ignored
  b:
    command: [python, -c, "print(1)"]
    environment: {N: 3, B: true}
    depends_on: {a: {condition: service_healthy}, c: {condition: service_started, required: false}}
    restart: on-failure:4
    deploy: {restart_policy: {delay: 50ms, window: 5s}}
    profiles: [p]
""")
    a, b = c.services["a"], c.services["b"]
    assert a.command == ["gesturebot", "service", "a", "--set", "x=1 2"]
    assert a.environment == {"FOO": "bar", "EMPTY": ""}
    assert a.restart == "no" and a.stop_grace_period == 90.0
    assert a.healthcheck.token == "tok" and a.healthcheck.interval == 0.25 and a.healthcheck.retries == 2
    assert b.environment == {"N": "3", "B": "true"}
    assert b.depends_on == {"a": "service_healthy", "c": "service_started"} and b.optional_deps == {"c"}
    assert (b.restart, b.max_attempts, b.restart_delay, b.restart_window) == ("on-failure", 4, 0.05, 5.0)
    assert c.backoff_factor == 3 and c.backoff_max == 2.0
    assert c.order == ["a", "b"]
    assert c.select() == ["a"] and c.select(profiles=["p"]) == ["a", "b"]


def test_restart_policy_condition_maps_and_must_agree():
    c = loads("services: {a: {command: x, deploy: {restart_policy: {condition: any, max_attempts: 2}}}}")
    assert c.services["a"].restart == "always" and c.services["a"].max_attempts == 2
    msg = refused("services: {a: {command: x, restart: always, deploy: {restart_policy: {condition: none}}}}")
    assert msg.startswith("services.a.deploy.restart_policy.condition:")


@pytest.mark.parametrize("text, field, words", [
    ("services: {static_classifier: {command: x, restart: sometimes}}",
     "services.static_classifier.restart", "expected one of no, on-failure, always"),
    ("services: {a: {command: x, image: nginx}}", "services.a.image", "unknown field"),
    ("services: {a: {command: x, healthcheck: {intervall: 1s}}}", "services.a.healthcheck.intervall", "unknown field"),
    ("services: {a: {command: x, depends_on: [b]}}", "services.a.depends_on", "unknown service 'b'"),
    ("services: {a: {command: x, depends_on: [b]}, b: {command: y, depends_on: {a: {}}}}",
     "services.a.depends_on", "dependency cycle a -> b -> a"),
    ("services: {a: {command: x, depends_on: {a2: {condition: service_ready}}}, a2: {command: y}}",
     "services.a.depends_on.a2.condition", "expected one of service_started"),
    ("services: {a: {command: x, stop_grace_period: soon}}", "services.a.stop_grace_period", "duration"),
    ("services: {a: {command: 3}}", "services.a.command", "expected `str | array`"),
    ("services: {a: {restart: always}}", "services.a.command", "required field is missing"),
    ("services: {a: {command: x, healthcheck: {test: [CMD, curl]}}}", "services.a.healthcheck.test", "LIVELINESS"),
    ("networks: {}\nservices: {a: {command: x}}", "networks", "unknown field"),
    ("services: []", "services", "mapping"),
    ("services: {a: {command: x, environment: {K: [1]}}}", "services.a.environment", "expected"),
])
def test_bad_files_are_refused_naming_the_field(text, field, words):
    msg = refused(text)
    assert msg.startswith(field + ":"), msg
    assert words in msg, msg


def test_durations():
    assert parse_duration("1m30s", "x") == 90 and parse_duration("500ms", "x") == 0.5
    assert parse_duration("1.5s", "x") == 1.5 and parse_duration(2, "x") == 2.0
    with pytest.raises(ComposeError):
        parse_duration("5 parsecs", "x")


def test_cli_refuses_bad_file_before_starting_anything(tmp_path):
    marker = tmp_path / "started"
    (tmp_path / "compose.yaml").write_text(f"""
services:
  good: {{command: [python, -c, "open('{marker}', 'w')"]}}
  bad: {{command: x, restart: sometimes}}
""")
    r = subprocess.run([sys.executable, "-m", "pipelines.cli", "up", "-f", str(tmp_path / "compose.yaml")],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert "services.bad.restart: expected one of no, on-failure, always" in r.stderr
    assert not marker.exists()
