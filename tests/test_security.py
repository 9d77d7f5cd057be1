"""Security (issue 7, part 4): loopback-only defaults, the router's authentication and ACL.

A real router (``python -m services.router`` with the shipped data/secure config) on the test's own
loopback port; clients authenticated with the shipped demo credentials. Figures are printed as
``FIGURE name=value`` lines (run with ``-s`` to see them; docs/reliability.md quotes them).
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

zenoh = pytest.importorskip("zenoh")

from runtime.bus import Bus  # noqa: E402
from runtime.config import BusConfig, load_bus_config, zenoh_config  # noqa: E402
from schemas.keys import INPUT_LOG, TOPICS  # noqa: E402
from services.router.node import AclPolicy, RouterConfig, acl_config, load_policy  # noqa: E402
from tests.waits import wait_for  # noqa: E402

pytestmark = pytest.mark.reliability

ROOT = Path(__file__).resolve().parent.parent
SECURE = ROOT / "data" / "secure"


def users() -> dict[str, str]:
    return dict(line.strip().split(":", 1) for line in (SECURE / "users.txt").read_text().splitlines() if line.strip())


def figure(name: str, value) -> None:
    print(f"FIGURE {name}={value}")


OUTSIDER_TLS = {"root_ca_certificate": "data/secure/tls/ca.pem", "certificate": "data/secure/tls/outsider.pem",
                "private_key": "data/secure/tls/outsider.key", "mutual": True}


def client_config(user: str | None, port: int, namespace: str, password: str | None = None, **over) -> BusConfig:
    """The shipped bus config of ``user`` (password and certificate) pointed at the test's router.
    Anyone else (``user`` None or not shipped) holds the ``outsider`` certificate: signed by the CA
    but in no policy, so that what is tested is the password and ACL layer behind TLS."""
    endpoint = [f"tls/localhost:{port}"]
    if password is not None:
        over["password"] = password
    if user is not None and (SECURE / "bus" / f"{user}.yaml").exists():
        return load_bus_config(str(SECURE / "bus" / f"{user}.yaml"), namespace=namespace, connect=endpoint, **over)
    who = {"user": user} if user is not None else {}
    return load_bus_config(namespace=namespace, connect=endpoint, tls=OUTSIDER_TLS, **{"mode": "client", **who, **over})


@pytest.fixture(scope="module")
def shipped_certs():
    """The secure profile's TLS material, made by `gesturebot certs` when this checkout has none."""
    if shutil.which("openssl") is None:
        pytest.skip("needs the openssl command (gesturebot certs)")
    from pipelines.commands.certs import make_all, principals

    make_all(SECURE / "tls", principals(str(SECURE / "policy.yaml")) + ["outsider"])
    return SECURE / "tls"


@pytest.fixture
def router(bus_config, tmp_path, shipped_certs):
    """The shipped secure router on the test's port and namespace; the dictionary also holds an
    ``intruder`` that authenticates but is not in the policy."""
    users_file = tmp_path / "users.txt"
    users_file.write_text((SECURE / "users.txt").read_text() + "intruder:intruder-pw\n")
    env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port))
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.router", "--config", str(SECURE / "router.yaml"),
         "--set", f"users_file={users_file}", "--bus", str(SECURE / "bus" / "router.yaml")],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # the router is up when the runner's own (read-only) user can see its health token
        with Bus(client_config("runner", bus_config.port, bus_config.namespace)) as probe:
            assert wait_for(lambda: "router" in probe.alive(timeout=0.3), 10.0), "router never healthy"
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


# ----------------------------------------------------------------------------- static checks


def test_default_bus_and_router_bind_loopback_only():
    import json

    for cfg in (BusConfig(), BusConfig(mode="router"), BusConfig(mode="client", connect=["tcp/127.0.0.1:7447"])):
        listen = json.loads(zenoh_config(cfg).get_json("listen/endpoints"))
        assert all(e.startswith("tcp/127.0.0.1:") for e in listen), (cfg.mode, listen)
        assert json.loads(zenoh_config(cfg).get_json("scouting/multicast/enabled")) is False
    from services.router.node import router_zenoh_config

    zc = router_zenoh_config(load_cfg_router(), BusConfig(port=7999))
    assert json.loads(zc.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7999"]


def load_cfg_router() -> RouterConfig:
    from runtime.config import load_struct, read_yaml

    cfg = load_struct(RouterConfig, read_yaml(SECURE / "router.yaml"), "router")
    return RouterConfig(name=cfg.name, listen=cfg.listen, users_file=str(SECURE / "users.txt"),
                        policy_file=str(SECURE / "policy.yaml"))


def test_shipped_policy_grants_each_topic_to_one_publisher_only(shipped_certs):
    policy = load_policy(load_cfg_router())
    owners: dict[str, list[str]] = {}
    for who, grant in policy.principals.items():
        for topic in grant.publish:
            owners.setdefault(topic, []).append(who)
    assert owners["robot/cmd"] == ["bt_executor"]
    assert owners["hand/frame"] == ["hand_source"]
    assert sorted(owners.pop("robot/stop")) == ["bt_executor", "operator", "viewer"]  # the stations
    assert all(len(v) == 1 for v in owners.values()), owners
    assert set(owners) | {"robot/stop"} == set(TOPICS) - {INPUT_LOG}  # a service's own log key goes with its health token
    acl = acl_config(policy, "gb")
    assert acl["default_permission"] == "deny"
    puts = [r for r in acl["rules"] if "put" in r["messages"] and r["flows"] == ["ingress"]]
    assert any(r["key_exprs"] == ["gb/robot/cmd", "gb/bt/status", "gb/robot/stop"] for r in puts)
    # every principal has credentials and a client bus config with those credentials
    known = users()
    for who in policy.principals:
        assert who in known, who
        cfg = load_bus_config(str(SECURE / "bus" / f"{who}.yaml"))
        assert (cfg.user, cfg.password) == (who, known[who])
        assert cfg.mode == ("peer" if who == "runner" else "client")
        assert cfg.listen == [] and all(e.startswith("tls/localhost:") for e in cfg.connect)
        assert cfg.tls.mutual and cfg.tls.certificate == f"data/secure/tls/{who}.pem"


def test_policy_refuses_unknown_topics_and_auth_less_acl():
    from runtime.config import ConfigError, load_struct
    from services.router.node import router_zenoh_config

    with pytest.raises(ConfigError, match="unknown topic"):
        load_struct(AclPolicy, {"principals": {"x": {"publish": ["robot/cmdd"]}}}, "policy")
    with pytest.raises(ConfigError, match="needs authentication"):
        router_zenoh_config(RouterConfig(policy_file=str(SECURE / "policy.yaml")), BusConfig())


# ----------------------------------------------------------------------------- live router


def test_rogue_publishers_never_reach_the_robot(router, bus_config):
    """Only bt_executor's robot/cmd and only hand_source's hand/frame get through."""
    port, ns, n = bus_config.port, bus_config.namespace, 20
    got: dict[str, list[bytes]] = {"robot/cmd": [], "hand/frame": []}
    lock = threading.Lock()

    def keep(topic):
        def on(_key, payload):
            with lock:
                got[topic].append(payload)
        return on

    with Bus(client_config("sim_robot", port, ns)) as robot, \
            Bus(client_config("static_classifier", port, ns)) as classifier, \
            Bus(client_config("bt_executor", port, ns)) as executor, \
            Bus(client_config("hand_source", port, ns)) as hand, \
            Bus(client_config("viewer", port, ns)) as viewer, \
            Bus(client_config("intruder", port, ns, password="intruder-pw")) as intruder:
        robot.subscribe_topic("robot/cmd", keep("robot/cmd"))
        classifier.subscribe_topic("hand/frame", keep("hand/frame"))
        assert executor.wait_matched(["robot/cmd"], 5.0)
        assert hand.wait_matched(["hand/frame"], 5.0)
        rogues = [(viewer, "viewer"), (intruder, "intruder"), (hand, "hand_source")]
        for i in range(n):
            executor.put("robot/cmd", b"legit-cmd-%d" % i)
            hand.put("hand/frame", b"legit-frame-%d" % i)
            for bus, who in rogues:
                bus.put("robot/cmd", f"rogue-cmd-{who}-{i}".encode())  # the legit code path
            for bus, who in ((viewer, "viewer"), (intruder, "intruder"), (executor, "bt_executor")):
                bus.put("hand/frame", f"rogue-frame-{who}-{i}".encode())
        # legit traffic is in order behind the rogue puts: once the last legit one is here, any
        # rogue message would have been too
        assert wait_for(lambda: len(got["robot/cmd"]) >= n and len(got["hand/frame"]) >= n, 5.0)
        time.sleep(0.3)
    with lock:
        cmds, frames = list(got["robot/cmd"]), list(got["hand/frame"])
    rogue_cmds = [c for c in cmds if c.startswith(b"rogue")]
    rogue_frames = [f for f in frames if f.startswith(b"rogue")]
    figure("legit_commands_delivered", f"{len(cmds) - len(rogue_cmds)}/{n}")
    figure("rogue_commands_sent", n * len(rogues))
    figure("rogue_commands_delivered", len(rogue_cmds))
    figure("rogue_hand_frames_sent", n * 3)
    figure("rogue_hand_frames_delivered", len(rogue_frames))
    assert rogue_cmds == [] and rogue_frames == []
    assert cmds == [b"legit-cmd-%d" % i for i in range(n)]
    assert frames == [b"legit-frame-%d" % i for i in range(n)]


def test_the_robots_stop_guard_works_through_the_acl(router, bus_config, tmp_path):
    """sim_robot's stop guard runs as the sim_robot principal (its bus config and password): the
    operator's stop key reaches it and its acknowledgement reaches the operator (it answers while
    the robot's own process is frozen: tests/test_stop_guard.py)."""
    from tests.test_stop_guard import StateLog, ends_still_in_order, robot, stop_while_frozen, write_bus

    port, ns = bus_config.port, bus_config.namespace
    bus_file = write_bus(client_config("sim_robot", port, ns), tmp_path / "sim_robot.yaml")
    with Bus(client_config("operator", port, ns)) as operator, Bus(client_config("bt_executor", port, ns)) as executor:
        log = StateLog(operator)
        with robot(bus_file, operator) as proc:
            assert executor.wait_matched(["robot/cmd"], 5.0) and operator.wait_matched(["robot/stop"], 5.0)
            ends_still_in_order(log, stop_while_frozen(proc, operator, executor, log, "secure"))


def test_clients_without_valid_credentials_cannot_connect(router, bus_config):
    port, ns = bus_config.port, bus_config.namespace
    attempts = {
        "no credentials": client_config(None, port, ns),
        "wrong password": client_config("bt_executor", port, ns, password="guess"),
        "unknown user": client_config("mallory", port, ns, password="x"),
    }
    refused = 0
    for what, cfg in attempts.items():
        with pytest.raises(zenoh.ZError):
            zenoh.open(zenoh_config(cfg)).close()
            pytest.fail(f"{what}: the session opened")
        refused += 1
    # a peer does not fail to open (it retries in the background), but it never gets a link
    peer = client_config(None, port, ns, mode="peer", listen=[])
    got = []
    with Bus(peer) as p, Bus(client_config("bt_executor", port, ns)) as executor:
        p.subscribe(f"{ns}/**", lambda k, payload: got.append(k))
        time.sleep(1.2)
        assert list(p.session.info.routers_zid()) == [] and list(p.session.info.peers_zid()) == []
        for i in range(5):
            executor.session.put(executor.key("robot/cmd"), b"x")
        time.sleep(0.3)
    assert got == []
    figure("unauthenticated_connects_refused", f"{refused}/{len(attempts)}")
    figure("unauthenticated_peer_links", 0)


def test_router_stops_on_sigterm(router):
    router.send_signal(signal.SIGTERM)
    assert router.wait(5) == 0
    out = router.stdout.read()
    assert "router up" in out and "router down" in out, out


# ----------------------------------------------------------------------------- the secure compose file


def test_secure_compose_file_puts_every_service_behind_the_router(shipped_certs):
    from pipelines.engines.compose import load, service_invocation

    compose = load(ROOT / "compose.secure.yaml")
    default = load(ROOT / "compose.yaml")
    assert compose.order[0] == "router"
    # the same dataflow as compose.yaml (services and their start dependencies), behind the router
    assert set(compose.services) == set(default.services) | {"router"}
    for name, spec in default.services.items():
        secure = {k: v for k, v in compose.services[name].depends_on.items() if k != "router"}
        assert secure == spec.depends_on, name
    for name, spec in compose.services.items():
        inv = service_invocation(spec.command)
        # a profile's service may play another's part (the webcam is the hand source), as that principal
        assert inv is not None and (inv[0] == name or spec.profiles), spec.command
        opts = inv[1]
        assert opts[opts.index("--bus") + 1] == f"data/secure/bus/{inv[0]}.yaml"
        assert (SECURE / "bus" / f"{inv[0]}.yaml").exists()
        if name != "router":
            assert spec.depends_on["router"] == "service_healthy", name
            assert load_bus_config(str(SECURE / "bus" / f"{inv[0]}.yaml")).mode == "client"


def test_runner_starts_the_secure_router_and_sees_health_through_the_acl(bus_config, tmp_path, shipped_certs):
    """`gesturebot up -f compose.secure.yaml` with the runner's bus config: the router first, then a
    client service (bt_executor's credentials and certificate) once the router is healthy, over
    mutual TLS; both healthy."""
    port, ns = bus_config.port, bus_config.namespace
    for who in ("runner", "bt_executor"):
        text = (SECURE / "bus" / f"{who}.yaml").read_text().replace(":7447", f":{port}")
        (tmp_path / f"{who}.yaml").write_text(text)
    router = yaml.safe_load((ROOT / "compose.secure.yaml").read_text())["services"]["router"]
    service = ("import signal, sys, time; from runtime.bus import Bus; from runtime.config import load_bus_config; "
               f"b = Bus(load_bus_config({str(tmp_path / 'bt_executor.yaml')!r})); b.declare_health('bt_executor'); "
               "print('client up', flush=True); "
               "signal.signal(signal.SIGTERM, lambda *_: (b.close(), sys.exit(0))); time.sleep(60)")
    compose = {"services": {
        "router": {**router, "working_dir": str(ROOT)},
        "bt_executor": {"command": ["python", "-c", service], "healthcheck": {"interval": "200ms"},
                        "depends_on": {"router": {"condition": "service_healthy"}}, "stop_grace_period": "5s"}}}
    (tmp_path / "compose.yaml").write_text(yaml.safe_dump(compose))
    env = dict(os.environ, GB_NAMESPACE=ns, GB_PORT=str(port), GB_BUS_CONFIG=str(tmp_path / "runner.yaml"),
               PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "pipelines.cli", "up", "-f", str(tmp_path / "compose.yaml"),
                             "--no-color"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=ROOT, start_new_session=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)
    reader.start()
    try:
        assert wait_for(lambda: any("bt_executor healthy" in l for l in lines), 30.0), "".join(lines)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGINT)
        proc.wait(30)
        reader.join(5)
    out = "".join(lines)
    idx = lambda needle: next(i for i, l in enumerate(lines) if needle in l)  # noqa: E731
    assert idx("router healthy") < idx("bt_executor started") < idx("bt_executor healthy"), out
    assert "router stopped (exited with code 0)" in out, out
    assert proc.returncode == 0, out


# ----------------------------------------------------------------------------- mutual TLS


def make_pki(d: Path, names: list[str]) -> None:
    """A throwaway CA (ca.pem) with one certificate per name (CN=name), and a forged one
    (forged.pem, CN=bt_executor) from another CA, by `gesturebot certs`' own functions."""
    from pipelines.commands.certs import make_ca, make_cert

    for ca in ("ca", "evil"):
        make_ca(d, ca, days=1)
    for n in names:
        make_cert(d, n, days=1)
    make_cert(d, "bt_executor", out="forged", ca="evil", days=1)


def test_mutual_tls_identities_and_acl(bus_config, tmp_path):
    """Mutual TLS instead of passwords: the ACL subject is the client certificate's common name."""
    from runtime.config import TlsConfig
    from services.router.node import Grant, Router

    if shutil.which("openssl") is None:
        pytest.skip("needs the openssl command to make a test CA")
    make_pki(tmp_path, ["router", "bt_executor", "sim_robot", "viewer"])
    port, ns = bus_config.port, bus_config.namespace

    def tls(who: str | None) -> TlsConfig:
        if who is None:
            return TlsConfig(root_ca_certificate=str(tmp_path / "ca.pem"))
        return TlsConfig(root_ca_certificate=str(tmp_path / "ca.pem"), certificate=str(tmp_path / f"{who}.pem"),
                         private_key=str(tmp_path / f"{who}.key"), mutual=True)

    def client(who):
        return BusConfig(namespace=ns, mode="client", connect=[f"tls/localhost:{port}"], tls=tls(who))

    policy = AclPolicy(identity="cert_common_name", principals={
        "bt_executor": Grant(publish=["robot/cmd"]), "sim_robot": Grant(), "viewer": Grant()})
    stop, ready = threading.Event(), threading.Event()
    router_bus = BusConfig(namespace=ns, mode="router", listen=[f"tls/127.0.0.1:{port}"], tls=tls("router"))
    thread = threading.Thread(target=Router(RouterConfig(policy=policy)).serve, args=(router_bus, stop, ready))
    thread.start()
    try:
        assert ready.wait(10)
        got = []
        with Bus(client("sim_robot")) as robot, Bus(client("bt_executor")) as executor, Bus(client("viewer")) as viewer:
            robot.subscribe_topic("robot/cmd", lambda _t, p: got.append(p))
            assert executor.wait_matched(["robot/cmd"], 5.0)
            for i in range(10):
                viewer.put("robot/cmd", b"rogue")
                executor.put("robot/cmd", b"legit")
            assert wait_for(lambda: len(got) >= 10, 5.0)
            time.sleep(0.3)
        assert got == [b"legit"] * 10
        forged = client("bt_executor")
        forged.tls.certificate, forged.tls.private_key = str(tmp_path / "forged.pem"), str(tmp_path / "forged.key")
        for cfg in (client(None), forged, BusConfig(namespace=ns, mode="client", connect=[f"tcp/127.0.0.1:{port}"])):
            with pytest.raises(zenoh.ZError):
                zenoh.open(zenoh_config(cfg)).close()
        figure("mtls_rogue_commands_delivered", got.count(b"rogue"))
        figure("mtls_refused_connects", "3/3 (no client certificate, certificate from another CA, plain TCP)")
    finally:
        stop.set()
        thread.join(10)
