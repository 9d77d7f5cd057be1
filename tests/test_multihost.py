"""Many machines (issue 7, part 5): the dataflow split over three network namespaces joined by a
Zenoh router, started by the runner with per-service endpoints; links cut for 2 s and restored.

Hosts are network namespaces made by this test: ``op`` (hand_source and the classifiers),
``brain`` (intent_fuser, bt_executor), ``robot`` (sim_robot, pose_source) and ``hub`` (the router
and the runner). Each host reaches the hub over its own veth pair with link-local addresses
(169.254.7x.0/24), which exist only inside these namespaces; nothing is routed anywhere else.

Two tests:

* ``test_real_services_on_three_hosts_survive_a_link_cut``: the REAL services of compose.yaml on
  the put_into_bowl scenario (the simulated operator performing its sentence), each started by
  the runner (pipelines/engines/runner.py, as in pipelines/live_scenario.py) with ``ip netns exec <host>``
  and its own bus file (a client of the router's address on its link). The robot host's link is
  cut for 2 s while the arm moves; the test asserts from the simulator's ground truth that the
  can still ends in the bowl, that the one intent and every robot command ran once, and reports
  what was lost per key (gaps in stamps / seqs seen at the hub, and the services' own counters).
  The runner and the bus watch (tests/test_crash.py's ``live_pipeline`` and ``Tap``) run in the
  hub, in a child process (``python tests/test_multihost.py live ...``).
* ``test_three_hosts_survive_link_cuts``: *probes* with the pipeline's names, topics and shape,
  not the real nodes: they stamp every message with an end-to-end sequence number so the
  receivers can count exactly what was lost and duplicated on each hop (the real messages carry
  no end-to-end sequence). Run as a script (``python tests/test_multihost.py probe ...``) it is one
  such probe.

Figures are printed as ``FIGURE name=value`` lines (``pytest -s``); docs/reliability.md quotes them.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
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

pytestmark = pytest.mark.reliability

ROOT = Path(__file__).resolve().parent.parent
HOSTS = {"op": 71, "brain": 72, "robot": 73}        # host -> third octet of its link
PORT = 7447                                         # the router's port inside the hub namespace
RATE_HZ = 50.0
# name -> (host, subscribes, publishes, role): a source publishes at RATE_HZ, a relay republishes
# each message of its first input with the same sequence number, a sink only counts.
PROBES = {
    "sim_robot": ("robot", ["robot/cmd"], None, "sink"),
    "bt_executor": ("brain", ["intent", "scene/objects"], "robot/cmd", "relay"),
    "intent_fuser": ("brain", ["hand/frame", "gesture/static"], "intent", "relay"),
    "static_classifier": ("op", ["hand/frame"], "gesture/static", "relay"),
    "pose_source": ("robot", [], "scene/objects", "source"),
    "hand_source": ("op", [], "hand/frame", "source"),
}
# consumers start before producers (the runner waits for each dependency's health token)
DEPENDS = {"sim_robot": [], "bt_executor": ["sim_robot"], "intent_fuser": ["bt_executor"],
           "static_classifier": ["intent_fuser"], "pose_source": ["bt_executor"],
           "hand_source": ["static_classifier", "intent_fuser"]}


# ----------------------------------------------------------------------------- the probe process


def probe_main(argv: list[str]) -> int:
    import msgspec

    from runtime.bus import Bus
    from runtime.config import load_bus_config

    ap = argparse.ArgumentParser()
    ap.add_argument("name")
    ap.add_argument("--bus", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    _host, subs, pub, role = PROBES[args.name]
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    lock = threading.Lock()
    received: dict[str, list] = {t: [] for t in subs}
    outbox: list = []
    sent, sent_t = 0, []
    enc, dec = msgspec.msgpack.Encoder(), msgspec.msgpack.Decoder()
    with Bus(load_bus_config(args.bus), match_timeout=5.0) as bus:
        def on(topic, payload):
            seq, t_sent = dec.decode(payload)
            with lock:
                received[topic].append((seq, t_sent, time.time()))
                if role == "relay" and topic == subs[0]:
                    outbox.append((seq, t_sent))

        for t in subs:
            bus.subscribe_topic(t, on)
        if pub:
            bus.publisher(pub)
        bus.declare_health(args.name)
        print(f"{args.name} up: in {subs} out {pub}", flush=True)
        next_t = time.monotonic()
        while not stop.is_set():
            if role == "source":
                sent_t.append(time.time())
                bus.put(pub, enc.encode((sent, sent_t[-1])))
                sent += 1
                next_t += 1.0 / RATE_HZ
                stop.wait(max(0.0, next_t - time.monotonic()))
                continue
            with lock:
                todo, outbox[:] = list(outbox), []
            for seq, t_sent in todo:
                bus.put(pub, enc.encode((seq, t_sent)))
                sent += 1
            stop.wait(0.002)
        time.sleep(0.3 if role == "sink" else 0.1)
    with lock:
        report = {"name": args.name, "sent": sent, "sent_t": sent_t, "received": received}
    Path(args.out).write_text(json.dumps(report))
    for t, rows in received.items():
        seqs = [r[0] for r in rows]
        gaps = [(a + 1, b - 1) for a, b in zip(seqs, seqs[1:]) if b > a + 1]
        print(f"{args.name}: {t}: {len(seqs)} received, {len(seqs) - len(set(seqs))} duplicates, "
              f"lost {sum(b - a + 1 for a, b in gaps)} in {len(gaps)} gap(s) {gaps}", flush=True)
    return 0


# ----------------------------------------------------------------------------- the hosts


def sh(*argv: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(list(argv), capture_output=True, text=True, check=check, timeout=20)


class Netns:
    """The four namespaces and three veth pairs; ``remove()`` undoes everything it made."""

    def __init__(self, tag: str) -> None:
        self.hub = f"gb{tag}-hub"
        self.names = {h: f"gb{tag}-{h}" for h in HOSTS}
        self.made: list[str] = []

    def create(self) -> None:
        for ns in [self.hub, *self.names.values()]:
            sh("ip", "netns", "add", ns)
            self.made.append(ns)
            sh("ip", "-n", ns, "link", "set", "lo", "up")
        for host, octet in HOSTS.items():
            ns, hub_if, host_if = self.names[host], f"hub-{host}", f"eth-{host}"
            sh("ip", "link", "add", hub_if, "netns", self.hub, "type", "veth", "peer", "name", host_if, "netns", ns)
            sh("ip", "-n", self.hub, "addr", "add", f"169.254.{octet}.1/24", "dev", hub_if)
            sh("ip", "-n", ns, "addr", "add", f"169.254.{octet}.2/24", "dev", host_if)
            sh("ip", "-n", self.hub, "link", "set", hub_if, "up")
            sh("ip", "-n", ns, "link", "set", host_if, "up")

    def link(self, host: str, up: bool) -> None:
        sh("ip", "-n", self.hub, "link", "set", f"hub-{host}", "up" if up else "down")

    def remove(self) -> None:
        for ns in reversed(self.made):
            sh("ip", "netns", "del", ns, check=False)   # deleting a namespace deletes its veths
        self.made.clear()


def netns_or_skip(tag: str) -> Netns:
    if os.geteuid() != 0:
        pytest.skip("needs root to make network namespaces")
    if shutil.which("ip") is None:
        pytest.skip("needs iproute2 (`ip`)")
    net = Netns(tag)
    try:
        sh("ip", "netns", "add", net.hub)
    except subprocess.CalledProcessError as exc:
        pytest.skip(f"`ip netns add` failed: {exc.stderr.strip()}")
    sh("ip", "netns", "del", net.hub, check=False)
    return net


def bus_file(path: Path, mode: str, connect: list[str], listen: list[str] | None = None) -> str:
    data = {"namespace": "gb", "mode": mode, "connect": connect, "listen": listen or [], "lease_ms": 2000}
    path.write_text(yaml.safe_dump(data))
    return str(path)


def router_service(tmp: Path) -> dict:
    """The router, in the hub: listening on loopback (the runner, the watch) and on each host's link."""
    hub_listen = ["tcp/127.0.0.1:%d" % PORT] + [f"tcp/169.254.{o}.1:{PORT}" for o in HOSTS.values()]
    return {"command": ["python", "-m", "services.router", "--bus", bus_file(tmp / "router.yaml", "router", [], hub_listen)],
            "working_dir": str(ROOT), "healthcheck": {"interval": "200ms"}, "stop_grace_period": "5s"}


def compose_for(net: Netns, tmp: Path) -> str:
    """Router and runner in the hub; each probe in its host's namespace with its own endpoint."""
    services: dict = {"router": router_service(tmp)}
    for name, (host, _subs, _pub, _role) in PROBES.items():
        endpoint = f"tcp/169.254.{HOSTS[host]}.1:{PORT}"
        deps = {d: {"condition": "service_healthy"} for d in ["router", *DEPENDS[name]]}
        services[name] = {
            "command": ["ip", "netns", "exec", net.names[host], sys.executable, str(Path(__file__).resolve()),
                        "probe", name, "--bus", bus_file(tmp / f"{name}.bus.yaml", "client", [endpoint]),
                        "--out", str(tmp / f"{name}.json")],
            "depends_on": deps, "healthcheck": {"interval": "200ms", "start_period": "20s"},
            "stop_grace_period": "5s"}
    path = tmp / "compose.multihost.yaml"
    path.write_text(yaml.safe_dump({"name": "gesturebot-multihost", "services": services}, sort_keys=False))
    return str(path)


# ----------------------------------------------------------------------------- the real services

SERVICE_HOSTS = {"hand_source": "op", "static_classifier": "op", "swipe_detector": "op",
                 "intent_fuser": "brain", "bt_executor": "brain", "sim_robot": "robot", "pose_source": "robot"}
SCENARIO = "put_into_bowl"


def multihost_compose(names: dict[str, str], tmp: Path, seed: int, speed: float):
    """compose.yaml with the scenario's settings (live_scenario.scenario_compose), the router first,
    and each service run in its host's namespace as a client of the router's address on its link."""
    from pipelines.engines.compose import Compose, loads
    from pipelines.live_scenario import scenario_compose
    from pipelines.engines.runner import resolve_command

    scenario, base = scenario_compose(SCENARIO, seed, speed)
    router = loads(yaml.safe_dump({"services": {"router": router_service(tmp)}})).services["router"]
    services = {"router": router}
    for name in base.select():
        spec, host = base.services[name], SERVICE_HOSTS[name]
        bus = bus_file(tmp / f"{name}.bus.yaml", "client", [f"tcp/169.254.{HOSTS[host]}.1:{PORT}"])
        services[name] = dataclasses.replace(
            spec, command=["ip", "netns", "exec", names[host], *resolve_command(spec.command), "--bus", bus],
            depends_on={**spec.depends_on, "router": "service_healthy"})
    return scenario, Compose(services=services, name="gesturebot-multihost", order=list(services),
                             backoff_factor=base.backoff_factor, backoff_max=base.backoff_max)


def stamp_gaps(stamps: list[float], period: float) -> dict:
    """Gaps over 3 periods in a stream's stamps, and about how many messages they lost."""
    gaps = [(a, b - a) for a, b in zip(stamps, stamps[1:]) if b - a > 3 * period]
    return {"received": len(stamps), "gaps": len(gaps), "lost": int(sum(round(g / period) - 1 for _, g in gaps)),
            "longest_s": round(max((g for _, g in gaps), default=0.0), 3)}


def live_main(argv: list[str]) -> int:
    """In the hub: run the real services across the hosts, cut ``--cut``'s link for 2 s while the
    arm moves, and write what happened to ``--out`` (JSON) for the test to judge."""
    import random

    from pipelines.scenarios import evaluate
    from runtime.codec import decode
    from runtime.config import BusConfig
    from schemas import INTENT_ENDED, HandFrame, RobotState, SceneObjects, SimState
    from schemas.domain import SENTENCE_ENDED
    from tests.test_crash import live_pipeline
    from tests.waits import wait_for

    ap = argparse.ArgumentParser()
    ap.add_argument("--tag", required=True)
    ap.add_argument("--tmp", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--cut", default="robot")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--speed", type=float, default=3.0)
    args = ap.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))   # the test's timeout: stop the services on the way out
    net = Netns(args.tag)
    scenario, compose = multihost_compose(net.names, Path(args.tmp), args.seed, args.speed)
    bus_cfg = BusConfig(namespace="gb", mode="peer", connect=[f"tcp/127.0.0.1:{PORT}"])
    stamps: dict[str, list[float]] = {"sim/state": [], "robot/state": [], "scene/objects": []}
    seqs: list[int] = []
    decoders = {"sim/state": SimState, "robot/state": RobotState, "scene/objects": SceneObjects}

    def on_stream(topic: str, payload: bytes) -> None:
        if topic == "hand/frame":
            seqs.append(decode(payload, HandFrame).seq)
        else:
            stamps[topic].append(decode(payload, decoders[topic]).stamp)

    result: dict = {"cut": args.cut}
    with live_pipeline(compose, compose.order, bus_cfg) as (runner, tap, log):
        for topic in (*stamps, "hand/frame"):
            tap.bus.subscribe_topic(topic, on_stream)
        moving = lambda: tap.executing() and tap.last_robot.holding == "can"  # noqa: E731
        result["moving"] = wait_for(moving, 90)
        if result["moving"]:
            time.sleep(random.Random(args.seed).uniform(0.0, 0.3))
            down = time.time()
            net.link(args.cut, up=False)
            time.sleep(2.0)
            net.link(args.cut, up=True)
            result["cut_at"], result["restored_at"] = down, time.time()
            result["ended"] = wait_for(lambda: bool(tap.intents) and all(
                i.id in tap.status and tap.status[i.id].state in INTENT_ENDED
                for i in tap.intents), 90)
            time.sleep(0.5)
            result["stats"] = {n: tap.bus.query_stats(n, timeout=2.0) for n in SERVICE_HOSTS}
        result["log"] = log.getvalue()[-6000:]
    with tap.lock:
        ok, detail = (evaluate(scenario.success[0], tap.first_sim, tap.last_sim, tap.first_robot, tap.last_robot)
                      if tap.last_sim is not None else (False, "no sim/state"))
        cmd_ids = [c.id for _, c in tap.commands]
        after = [t for t in tap.arrivals["robot/state"] if t >= result.get("restored_at", 1e18)]
        result.update(
            success=ok, detail=detail, intents=[[i.id, i.action, i.objects] for i in tap.intents],
            results={i.id: tap.status[i.id].state for i in tap.intents if i.id in tap.status},
            reasons={i.id: tap.status[i.id].reason for i in tap.intents if i.id in tap.status},
            robot_commands=[[round(t - result.get("cut_at", 0), 2), m.command.id, m.command.state, m.command.reason]
                            for (t, m), (_, prev) in zip(tap.robots[1:], tap.robots) if m.command and (
                                prev.command is None or (prev.command.id, prev.command.state) != (m.command.id, m.command.state))],
            sentences=[[m.episode_id, m.state, m.action, m.missing, m.refusal] for _, m in tap.sentences
                       if m.state in SENTENCE_ENDED][-6:],
            commands=len(cmd_ids), duplicate_commands=len(cmd_ids) - len(set(cmd_ids)),
            rejected=sorted({m.command.reason for _, m in tap.robots if m.command and m.command.state == "rejected"}),
            resume_s=round(after[0] - result["restored_at"], 3) if after else None,
            streams={t: stamp_gaps(v, 0.01) for t, v in stamps.items() if t != "scene/objects"},
            scene=stamp_gaps(stamps["scene/objects"], 0.1) | {"period_s": 0.1},
            hand_frames={"received": len(seqs), "missing_seqs": (max(seqs) - min(seqs) + 1 - len(set(seqs))) if seqs else 0,
                         "duplicates": len(seqs) - len(set(seqs))})
    Path(args.out).write_text(json.dumps(result))
    return 0




# ----------------------------------------------------------------------------- the tests


@pytest.mark.timeout(300)
def test_real_services_on_three_hosts_survive_a_link_cut(tmp_path):
    tag = str(os.getpid() % 100000)
    net = netns_or_skip(tag)
    out_json = tmp_path / "live.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT), GB_NAMESPACE="gb", GB_PORT=str(PORT))
    env.pop("GB_BUS_CONFIG", None)
    try:
        net.create()
        proc = subprocess.Popen(["ip", "netns", "exec", net.hub, sys.executable, str(Path(__file__).resolve()), "live",
                                 "--tag", tag, "--tmp", str(tmp_path), "--out", str(out_json), "--cut", "robot"],
                                cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            output, _ = proc.communicate(timeout=220)
        except subprocess.TimeoutExpired:
            proc.terminate()                      # live_main stops the runner and its services
            output, _ = proc.communicate(timeout=80)
    finally:
        if proc.poll() is None:
            proc.kill()
        net.remove()
    assert out_json.exists(), output[-4000:]
    r = json.loads(out_json.read_text())
    log = r["log"]
    # what each side saw, so a failure tells a silent link (hub streams, resume_s) from a stalled
    # service (its own sent counters still rising or not)
    seen = json.dumps({k: r.get(k) for k in ("sentences", "intents", "results", "reasons", "robot_commands",
                                             "rejected", "hand_frames", "detail", "resume_s", "streams",
                                             "scene", "stats")})
    assert r["moving"], f"the arm never carried the can: {seen}\n" + log
    assert r["ended"], f"the intent never ended: {seen}\n" + log
    st = r["stats"]
    hop = {f"{src}->{dst} {topic}": st[src]["sent"].get(topic, 0) - st[dst]["received"].get(topic, 0)
           for src, dst, topic in (("sim_robot", "bt_executor", "robot/state"), ("sim_robot", "pose_source", "sim/state"),
                                   ("pose_source", "bt_executor", "scene/objects"),
                                   ("hand_source", "static_classifier", "hand/frame"),
                                   ("bt_executor", "sim_robot", "robot/cmd"))}
    print(f"FIGURE multihost_real faults_injected=1 (robot host's link cut 2 s while the arm carried the can) "
          f"survived={int(r['success'])}/1 resume_s={r['resume_s']} intents={r['intents']} results={r['results']} "
          f"commands={r['commands']} duplicate_commands={r['duplicate_commands']} rejected={r['rejected']} ({r['detail']})")
    print(f"FIGURE multihost_real lost_at_hub {json.dumps(r['streams'])} scene/objects={json.dumps(r['scene'])} "
          f"hand/frame={json.dumps(r['hand_frames'])}")
    print(f"FIGURE multihost_real lost_per_hop (producer's sent - consumer's received, services' counters) {json.dumps(hop)}")
    assert r["success"], f"{r['detail']}: {r['reasons']}; robot: {r['robot_commands']}\n" + log
    assert len(r["intents"]) == 1 and list(r["results"].values()) == ["succeeded"], (r["intents"], r["results"])
    assert r["duplicate_commands"] == 0 and r["rejected"] == [], r["rejected"]
    assert r["hand_frames"]["duplicates"] == 0
    # what was lost is reported: the robot's streams show the cut as one gap each, nothing else
    for topic in ("sim/state", "robot/state"):
        assert r["streams"][topic]["gaps"] == 1 and r["streams"][topic]["lost"] > 0, r["streams"]
    assert hop["sim_robot->bt_executor robot/state"] > 0 and r["resume_s"] is not None and r["resume_s"] < 5.0


def analyse(rows: list, sent_t: list[float], cuts: list[tuple[float, float]]) -> dict:
    """Counts at one receiver; a message "sent during a cut" left its source while a link was down;
    or up to 0.3 s before it, still on its way through the hops (the end-to-end path crosses three
    hosts and two services); or after the restore but before this receiver heard again (the sessions
    reconnect first: 0.05-0.6 s, longer on a loaded machine), and at least 0.2 s after it."""
    sent = len(sent_t)
    seqs = [r[0] for r in rows]
    unique = set(seqs)
    resume = []
    for _down, up in cuts:
        after = [r[2] for r in rows if r[2] >= up]
        resume.append(round(min(after) - up, 3) if after else None)
    lost = sorted(set(range(sent)) - unique)
    heard_again = [up + max(0.2, r if r is not None else 0.0) for (_down, up), r in zip(cuts, resume)]
    in_cut = [q for q in lost if any(down - 0.3 <= sent_t[q] <= back for (down, _up), back in zip(cuts, heard_again))]
    return {"sent": sent, "received": len(seqs), "lost": len(lost), "lost_outside_cuts": len(lost) - len(in_cut),
            "duplicates": len(seqs) - len(unique),
            "out_of_order": sum(1 for a, b in zip(seqs, seqs[1:]) if b < a), "resume_s": resume,
            "lost_seqs": lost}


def test_three_hosts_survive_link_cuts(tmp_path):
    tag = str(os.getpid() % 100000)
    net = netns_or_skip(tag)
    runner = None
    lines: list[str] = []
    cuts: list[tuple[float, float]] = []
    try:
        net.create()
        compose = compose_for(net, tmp_path)
        env = dict(os.environ, PYTHONPATH=str(ROOT), GB_NAMESPACE="gb", GB_PORT=str(PORT),
                   GB_BUS_CONFIG=bus_file(tmp_path / "runner.yaml", "peer", [f"tcp/127.0.0.1:{PORT}"]))
        runner = subprocess.Popen(
            ["ip", "netns", "exec", net.hub, sys.executable, "-m", "pipelines.cli", "up", "-f", compose, "--no-color"],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        reader = threading.Thread(target=lambda: lines.extend(iter(runner.stdout.readline, "")), daemon=True)
        reader.start()
        deadline = time.monotonic() + 40
        while not any("hand_source healthy" in l for l in lines):
            assert time.monotonic() < deadline and runner.poll() is None, "".join(lines)
            time.sleep(0.1)
        time.sleep(2.0)
        for host in ("op", "robot"):           # the operator's link, then the robot's
            down = time.time()
            net.link(host, up=False)
            time.sleep(2.0)
            net.link(host, up=True)
            cuts.append((down, time.time()))
            time.sleep(5.0)
        os.kill(runner.pid, signal.SIGINT)
        runner.wait(40)
        reader.join(5)
    finally:
        if runner is not None and runner.poll() is None:
            os.killpg(runner.pid, signal.SIGKILL)
            runner.wait(10)
        net.remove()
    out = "".join(lines)
    reports = {}
    for name in PROBES:
        path = tmp_path / f"{name}.json"
        assert path.exists(), f"{name} wrote no report\n{out}"
        reports[name] = json.loads(path.read_text())
    frames = reports["hand_source"]["sent_t"]
    scenes = reports["pose_source"]["sent_t"]
    hops = {
        "hand_source->static_classifier (op, same host)": analyse(reports["static_classifier"]["received"]["hand/frame"], frames, cuts),
        "hand_source->intent_fuser (op->brain)": analyse(reports["intent_fuser"]["received"]["hand/frame"], frames, cuts),
        "static_classifier->intent_fuser (op->brain)": analyse(reports["intent_fuser"]["received"]["gesture/static"], frames, cuts),
        "pose_source->bt_executor (robot->brain)": analyse(reports["bt_executor"]["received"]["scene/objects"], scenes, cuts),
        "end to end hand/frame->robot/cmd (op->brain->robot)": analyse(reports["sim_robot"]["received"]["robot/cmd"], frames, cuts),
    }
    for hop, fig in hops.items():
        short = {k: v for k, v in fig.items() if k != "lost_seqs"}
        print(f"FIGURE hop {hop}: {json.dumps(short)}")
    e2e = hops["end to end hand/frame->robot/cmd (op->brain->robot)"]
    print(f"FIGURE faults_injected={len(cuts)} (2 s link cuts: op, robot)")
    print(f"FIGURE messages_lost_end_to_end={e2e['lost']}/{e2e['sent']} "
          f"(sent outside the cuts: {e2e['lost_outside_cuts']})")
    print(f"FIGURE duplicates={sum(h['duplicates'] for h in hops.values())}")
    print(f"FIGURE resume_s_after_restore={e2e['resume_s']}")
    survived = sum(1 for i in range(len(cuts)) if all(h["resume_s"][i] is not None for h in hops.values()))
    print(f"FIGURE faults_survived={survived}/{len(cuts)}")
    assert survived == len(cuts), (hops, out)
    assert all(h["duplicates"] == 0 and h["out_of_order"] == 0 for h in hops.values()), hops
    assert all(h["lost_outside_cuts"] == 0 for h in hops.values()), hops
    assert all(r <= 5.0 for h in hops.values() for r in h["resume_s"]), hops
    # what was lost is reported: every receiving probe printed its gaps
    assert out.count("duplicates, lost") >= 5, out


if __name__ == "__main__" and len(sys.argv) > 1 and sys.argv[1] in ("probe", "live"):
    sys.path.insert(0, str(ROOT))
    sys.exit((probe_main if sys.argv[1] == "probe" else live_main)(sys.argv[2:]))
