"""Many machines (issue 7, part 5): the dataflow split over three network namespaces joined by a
Zenoh router, started by the runner with per-service endpoints; links cut for 2 s and restored.

Hosts are network namespaces made by this test: ``op`` (hand_source, static_classifier),
``brain`` (intent_fuser, bt_executor), ``robot`` (sim_robot, pose_source) and ``hub`` (the router
and the runner). Each host reaches the hub over its own veth pair with link-local addresses
(169.254.7x.0/24), which exist only inside these namespaces; nothing is routed anywhere else.

The services are *probes* with the pipeline's names, topics and shape (hand/frame ->
gesture/static and intent -> robot/cmd across all three hosts, scene/objects back from the robot),
not the real nodes: they stamp every message with a sequence number so the receivers can count
what was lost and what was duplicated (the real nodes' messages carry no end-to-end sequence).
Run as a script (``python tests/test_multihost.py probe ...``) it is one such probe.

Figures are printed as ``FIGURE name=value`` lines (``pytest -s``); docs/reliability.md quotes them.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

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


if __name__ == "__main__" and len(sys.argv) > 1 and sys.argv[1] == "probe":
    sys.path.insert(0, str(ROOT))
    sys.exit(probe_main(sys.argv[2:]))


# ----------------------------------------------------------------------------- the test

import pytest  # noqa: E402
import yaml  # noqa: E402

pytestmark = pytest.mark.reliability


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


def compose_for(net: Netns, tmp: Path) -> str:
    """Router and runner in the hub; each probe in its host's namespace with its own endpoint."""
    hub_listen = ["tcp/127.0.0.1:%d" % PORT] + [f"tcp/169.254.{o}.1:{PORT}" for o in HOSTS.values()]
    services: dict = {"router": {
        "command": ["python", "-m", "services.router", "--bus", bus_file(tmp / "router.yaml", "router", [], hub_listen)],
        "working_dir": str(ROOT), "healthcheck": {"interval": "200ms"}, "stop_grace_period": "5s"}}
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


def analyse(rows: list, sent_t: list[float], cuts: list[tuple[float, float]]) -> dict:
    """Counts at one receiver; a message "sent during a cut" left its source while a link was down
    (or within 0.2 s of the restore, still queued behind the cut)."""
    sent = len(sent_t)
    seqs = [r[0] for r in rows]
    unique = set(seqs)
    resume = []
    for _down, up in cuts:
        after = [r[2] for r in rows if r[2] >= up]
        resume.append(round(min(after) - up, 3) if after else None)
    lost = sorted(set(range(sent)) - unique)
    in_cut = [q for q in lost if any(down <= sent_t[q] <= up + 0.2 for down, up in cuts)]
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
