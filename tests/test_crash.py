"""Crash tests under load (issue 7 item 2): the whole pipeline over live Zenoh (compose.yaml's
services started by the runner, plus the recorder), a two-sentence operator script on the
put_into_bowl scene, and services SIGKILLed one at a time at seeded random moments.

Asserted: each killed service is restarted by its restart policy (a new pid, its health token
back); messages keep flowing from it afterwards; no intent is executed twice or by two executor
lifetimes without an abort (robot/cmd ids per intent are unique and their ``/c<k>`` numbers only
grow; after the executor was killed during an intent, that intent gets nothing but the new
executor's ``/abort`` Stop and a ``failed`` status "executor restarted during <intent>: aborted");
every intent ends; and the recorder's file holds every hand frame the test's own subscriber heard.

The simulator and the hand source get a test each (one run of the scenario's own sentence, no
loop): the simulator is killed with the can in the gripper mid-motion and carries on from its
world snapshot (same clock, objects and grasp; the interrupted command reported failed; the
executor re-plans; the can still ends in the bowl); the hand source is killed with the hand in
view mid-sentence: the fuser drops the half-seen sentence, the restarted operator performs it again,
one intent runs once. Not killed here: the recorder itself (tests/test_recorder.py SIGKILLs it: at
most the last ~0.25 s are lost).
"""
from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import random
import signal
import threading
import time
from collections import defaultdict
from typing import Optional

import pytest

from pipelines.engines.compose import Service
from pipelines.live_scenario import scenario_compose
from pipelines.scenario_watch import Watch
from pipelines.recording import Recording
from pipelines.engines.runner import Runner
from schemas import INTENT_ENDED
from pipelines.scenarios import evaluate
from runtime.bus import Bus
from services.sim_robot.node import SimRobotConfig
from runtime.codec import Rejected, decode
from schemas import BtStatus, HandFrame, Intent, RobotCommand, RobotState, Sentence, SimState
from schemas.keys import TOPICS
from tests.waits import wait_for

pytestmark = pytest.mark.reliability

SCRIPT = "grab; point can | pinch; point bowl"
# service -> the topic that shows it works again after its restart
VICTIMS = {"static_classifier": ("gesture/static",), "pose_source": ("scene/objects",),
           "swipe_detector": ("gesture/dynamic",),
           "intent_fuser": ("sentence", "deixis", "feedback", "intent"), "bt_executor": ("bt/status",)}
RESTART_LIMIT_S = 15.0
SEED = 7


class Tap(Watch):
    """The live_scenario watch, plus every message's arrival time and the executor's traffic."""

    def __init__(self) -> None:
        super().__init__()
        self.arrivals: dict[str, list[float]] = defaultdict(list)
        self.commands: list[tuple[float, RobotCommand]] = []
        self.statuses: list[tuple[float, BtStatus]] = []
        self.frames: dict[int, float] = {}
        self.static_seqs: set[int] = set()
        self.running_cmd: dict[str, float] = {}    # intent id -> last time the robot ran one of its commands
        self.sims: list[tuple[float, SimState]] = []
        self.robots: list[tuple[float, RobotState]] = []
        self.sentences: list[tuple[float, Sentence]] = []
        self.frame_seqs: list[tuple[float, int]] = []

    def on(self, topic: str, payload: bytes) -> None:
        now = time.time()
        try:   # the hostile test puts garbage on every key: what a service refuses, the tap skips too
            msg = decode(payload, TOPICS[topic])
        except Rejected:
            return
        super().on(topic, payload)
        with self.lock:
            self.arrivals[topic].append(now)
            if topic == "robot/cmd":
                self.commands.append((now, msg))
            elif topic == "bt/status":
                self.statuses.append((now, msg))
            elif topic == "hand/frame":
                self.frames[msg.seq] = now
                self.frame_seqs.append((now, msg.seq))
            elif topic == "sim/state":
                self.sims.append((now, msg))
            elif topic == "sentence":
                self.sentences.append((now, msg))
            elif topic == "gesture/static":
                self.static_seqs.add(msg.frame_seq)
            elif topic == "robot/state":
                self.robots.append((now, msg))
                if msg.command is not None and msg.command.state in ("accepted", "running"):
                    self.running_cmd[msg.command.id.rpartition("/c")[0]] = now

    def count(self, topic: str, since: float) -> int:
        with self.lock:
            return sum(1 for t in self.arrivals[topic] if t > since)

    def executing(self) -> bool:
        with self.lock:
            return any(time.time() - t < 0.2 for t in self.running_cmd.values())

    def mid_intent(self) -> bool:
        """The robot runs a command of an intent that has not ended (executing() alone is still
        true for 0.2 s after an intent's last command, when the intent may have ended)."""
        with self.lock:
            return any(time.time() - t < 0.2 and not (i in self.status and self.status[i].state in INTENT_ENDED)
                       for i, t in self.running_cmd.items())


def story(tap: Tap, log) -> str:
    """A failed wait's message: what the pipeline did (the watch's trace) and the runner's log."""
    return "\n".join(["pipeline:", *tap.trace, "runner:", log.getvalue()[-3000:]])


def crash_compose(tmp_path, seed: int, speed: float, script: Optional[str] = SCRIPT, loop: bool = True):
    """put_into_bowl with ``script`` (None: the scenario's own sentence), looping or not, and the
    recorder (profile ``record``) writing to tmp_path/crash.mcap."""
    scenario, compose = scenario_compose("put_into_bowl", seed, speed, script=script)
    if loop:
        hs = compose.services["hand_source"]
        compose.services["hand_source"] = dataclasses.replace(hs, command=list(hs.command) + ["--set", "loop=true"])
    rec: Service = compose.services["recorder"]
    path = tmp_path / "crash.mcap"
    compose.services["recorder"] = dataclasses.replace(
        rec, command=["gesturebot", "service", "recorder", "--set", f"path={path}", "--set", "flush_s=0.1"])
    return scenario, compose, path


TAPPED = ("sim/state", "robot/state", "intent", "bt/status", "hand/frame", "robot/cmd",
          "gesture/static", "gesture/dynamic", "scene/objects", "sentence", "deixis", "feedback")


@contextlib.contextmanager
def live_pipeline(compose, names, bus_config):
    """The runner on ``names`` in a thread and a Tap on the bus; stops everything on exit.
    Yields (runner, tap, log)."""
    env = dict(os.environ, GB_NAMESPACE=bus_config.namespace, GB_PORT=str(bus_config.port))
    log = io.StringIO()
    runner = Runner(compose, names, out=log, color=False, bus_cfg=bus_config, env=env)
    thread = threading.Thread(target=runner.run, kwargs={"install_signals": False}, daemon=True)
    tap = Tap()
    with Bus(bus_config) as bus:
        for topic in TAPPED:
            bus.subscribe_topic(topic, tap.on)
        tap.bus = bus   # the watch's session, for more subscriptions and queries
        thread.start()
        try:
            assert wait_for(lambda: tap.first_hand is not None, 120), "the pipeline never started:\n" + story(tap, log)
            yield runner, tap, log
        finally:
            runner.stop_requested.set()
            thread.join(timeout=60)


def kill_and_wait(runner: Runner, tap: Tap, name: str, log) -> dict:
    """SIGKILL ``name``'s process group; wait until it is restarted: a new pid, running, and its
    health token back (after the old one's went: a killed process's token lives until Zenoh
    notices the closed session)."""
    p = runner.procs[name]
    old = p.pid
    was_executing = tap.mid_intent()
    t_kill = time.time()
    os.killpg(old, signal.SIGKILL)
    gone = wait_for(lambda: not runner.token_alive(name), 10, step=0.005)
    ok = gone and wait_for(lambda: p.pid != old and p.state == "running" and runner.token_alive(name)
                           and p.healthy, RESTART_LIMIT_S)
    assert ok, f"{name} not restarted within {RESTART_LIMIT_S}s:\n" + story(tap, log)
    return dict(service=name, killed_at=t_kill, old=old, new=p.pid, restart_s=time.time() - t_kill,
                executing=was_executing)


def ended(tap: Tap, intent_id: str) -> bool:
    with tap.lock:
        return intent_id in tap.status and tap.status[intent_id].state in INTENT_ENDED


def commands_by_intent(tap: Tap) -> dict[str, list[tuple[float, RobotCommand]]]:
    """robot/cmd per intent; asserts no command id twice and ``/c<k>`` numbers only growing (never
    restarted by a second lifetime)."""
    by_intent: dict[str, list[tuple[float, RobotCommand]]] = defaultdict(list)
    for t, c in tap.commands:
        by_intent[c.intent_id].append((t, c))
    for iid, cmds in by_intent.items():
        ids = [c.id for _, c in cmds]
        assert len(ids) == len(set(ids)), f"{iid}: a command id sent twice: {ids}"
        ks = [int(i.rpartition("/c")[2]) for i in ids if not i.endswith("/abort")]
        assert ks == sorted(set(ks)), f"{iid}: commands restarted from a second lifetime: {ids}"
    return by_intent


@pytest.mark.timeout(300)
def test_sigkill_each_service_under_load(tmp_path, bus_config):
    rng = random.Random(SEED)
    scenario, compose, mcap_path = crash_compose(tmp_path, SEED, speed=3.0)
    names = compose.select(profiles=["record"])
    assert "recorder" in names
    faults = []      # dicts: service, killed_at, old pid, new pid, restart_s, executing
    wall0 = time.time()
    with live_pipeline(compose, names, bus_config) as (runner, tap, log):
        # the executor is killed while it drives the robot (the case the abort exists for), at
        # a random moment into the first motion; the others at random moments of the run
        order = ["static_classifier", "bt_executor", "swipe_detector", "intent_fuser", "pose_source"]
        for name in order:
            if name == "bt_executor":
                assert wait_for(tap.executing, 60), "no intent ever ran:\n" + story(tap, log)
                time.sleep(rng.uniform(0.0, 0.4))
                # still, or again (the script loops), inside an intent: the case the abort exists for
                assert wait_for(tap.mid_intent, 60, step=0.005), "no intent ran again:\n" + story(tap, log)
            else:
                time.sleep(rng.uniform(0.3, 2.5))
            faults.append(kill_and_wait(runner, tap, name, log))
        # resumed end to end: a sentence begun after the last restart becomes an intent that
        # runs to its end (the operator's script loops)
        t_last = faults[-1]["killed_at"] + faults[-1]["restart_s"]

        def resumed() -> bool:
            with tap.lock:
                fresh = [i.id for i, t in zip(tap.intents, tap.arrivals["intent"]) if t > t_last + 1.0]
            return any(ended(tap, i) for i in fresh)

        assert wait_for(resumed, 120), "no intent ran to its end after the last restart:\n" + story(tap, log)
        time.sleep(1.0)
    out = log.getvalue()

    # ---- restarts, and flow after each -------------------------------------------------------------
    for f in faults:
        assert f"{f['service']} killed by SIGKILL; restarting" in out, out[-3000:]
    for f in faults:
        if f["service"] == "bt_executor":
            continue  # judged below: its abort status is its first word after the restart
        topics = VICTIMS[f["service"]]
        assert sum(tap.count(t, f["killed_at"] + f["restart_s"]) for t in topics) > 0, \
            f"no {topics} after {f['service']} came back:\n" + out[-4000:]
        f["resumed"] = True

    # ---- never twice, never half ---------------------------------------------------------------------
    by_intent = commands_by_intent(tap)
    duplicates = 0   # (commands_by_intent asserts it)
    ex = next(f for f in faults if f["service"] == "bt_executor")
    for iid, cmds in by_intent.items():
        later = [c.id for t, c in cmds if t > ex["killed_at"]]
        earlier = [c.id for t, c in cmds if t <= ex["killed_at"]]
        if earlier and later:   # an intent that straddles the executor's death gets only the abort
            assert later == [f"{iid}/abort"], f"{iid}: resumed by a second executor lifetime: {later}"
    final = {i.id: tap.status.get(i.id) for i in tap.intents}
    assert len({i.id for i in tap.intents}) == len(tap.intents), "an intent id was published twice"
    # an intent published while no executor lived (between its kill and its restart) reached nobody
    # who could run it; the operator's script goes on, so a sentence may land in that outage
    outage = (ex["killed_at"], ex["killed_at"] + ex["restart_s"])
    unheard = {i.id for i, t in zip(tap.intents, tap.arrivals["intent"]) if outage[0] <= t <= outage[1]}
    for iid, st in final.items():
        if (st is None or st.state not in INTENT_ENDED) and iid not in unheard:  # only the one the operator was making at the end
            assert iid == tap.intents[-1].id, f"intent {iid} never ended: {st}"
    aborted = [s for _, s in tap.statuses if s.reason.startswith("executor restarted during")]
    # the intent the executor was killed during: running then, never resumed, ended by the abort
    straddled = sorted({s.intent_id for t, s in tap.statuses if t <= ex["killed_at"] and s.state == "running"}
                       - {s.intent_id for t, s in tap.statuses if t <= ex["killed_at"] and s.state in INTENT_ENDED})
    assert ex["executing"] and len(straddled) == 1, straddled
    assert [s.intent_id for s in aborted] == straddled, [(s.intent_id, s.state, s.reason) for _, s in tap.statuses]
    assert aborted[0].state == "failed" and aborted[0].reason == f"executor restarted during {straddled[0]}: aborted"
    assert final[straddled[0]].state == "failed"
    stop_sent = [c.id for _, c in by_intent[straddled[0]] if c.id.endswith("/abort")]

    # ---- messages lost (hand frames the static classifier never answered) -------------------------------
    # a SIGKILL loses the classifier's inbox: frames it had not answered yet when it died (on a busy
    # machine it lags the tap by a few hundred ms), those after the last one it answered
    sc = next(f for f in faults if f["service"] == "static_classifier")
    unanswered = sorted(s for s in tap.frames if s not in tap.static_seqs)
    last_answered = max(s for s in tap.static_seqs if tap.frames.get(s, sc["killed_at"]) < sc["killed_at"])
    outside = [s for s in unanswered if not (s > last_answered and sc["killed_at"] - 1.0 <= tap.frames[s]
                                             <= sc["killed_at"] + sc["restart_s"] + 0.5)]
    assert len(outside) <= 3, f"gesture/static missing outside the classifier's outage: {outside[:10]}"

    # ---- the recording covers the run ------------------------------------------------------------------
    rec = Recording(mcap_path)
    # data messages: the input logs' start records come as each service starts, before the run does
    times = sorted(r.log_time / 1e9 for r in rec if r.topic != "input_log")
    assert times, rec.error
    # judged by what was lost, not by gaps in time: on a loaded machine the recorder (like every
    # process) can be starved for a while, and catches up without losing a message
    frames_rec = {decode(r.payload, HandFrame).seq for r in Recording(mcap_path) if r.topic == "hand/frame"}
    settled = max(tap.frames.values()) - 1.0   # the last second may still be in the recorder's queue at shutdown
    assert frames_rec, rec.error
    # frames before the recorder's first were sent before it subscribed
    rec_lost = sorted(s for s in tap.frames if s not in frames_rec and s > min(frames_rec))
    assert not [s for s in rec_lost if tap.frames[s] < settled], \
        f"hand frames the tap heard but the recording lacks: {rec_lost[:10]}"

    print(f"FIGURE crash faults_injected={len(faults)} survived={sum(1 for f in faults if f['new'] != f['old'])} "
          f"restart_s={ {f['service']: round(f['restart_s'], 2) for f in faults} } "
          f"executor_killed_mid_intent={ex['executing']} aborted={[s.intent_id for s in aborted]} abort_stop={stop_sent} "
          f"intents={[(i.action, i.objects, getattr(final[i.id], 'state', 'unheard')) for i in tap.intents]} "
          f"duplicate_commands={duplicates} static_unanswered={len(unanswered)} (outside outage {len(outside)}) "
          f"recording_max_gap_s={max((b - a for a, b in zip(times, times[1:])), default=0):.3f} "
          f"recorder_missed_frames={len(rec_lost)} run_s={time.time() - wall0:.1f}")


def test_fresh_executor_aborts_an_intent_left_running_once():
    """In-process: what the crash test relies on, on a fresh executor."""
    from pipelines.engines.catalog import make_node
    from schemas import CommandStatus

    ex = make_node("bt_executor")
    state = RobotState(stamp=3.0, q=[0.0] * 7, mode="busy",
                       command=CommandStatus(id="ep2-abc/c4", state="running", progress=0.3))
    out = ex.handle("robot/state", state)
    assert [(t, getattr(m, "id", None) or m.intent_id) for t, m in out] == [("robot/cmd", "ep2-abc/abort"),
                                                                           ("bt/status", "ep2-abc")]
    assert type(out[0][1].op).__name__ == "Stop" and out[0][1].intent_id == "ep2-abc"
    assert out[1][1].state == "failed" and out[1][1].reason == "executor restarted during ep2-abc: aborted"
    assert ex.handle("robot/state", state) == []                     # once
    assert ex.handle("intent", Intent(stamp=3.1, id="ep2-abc", action="pick", objects=["can"])) == []  # never resumed
    # a fresh executor whose first robot state shows an ended orphan: reported, nothing to stop
    ex2 = make_node("bt_executor")
    out = ex2.handle("robot/state", RobotState(stamp=3.0, q=[0.0] * 7,
                                               command=CommandStatus(id="ep7-z/c2", state="succeeded")))
    assert [(t, m.state, m.reason) for t, m in out] == [("bt/status", "failed", "executor restarted during ep7-z: aborted")]
    # later: a command of its own, one that has ended, or an id of another form: nothing
    for cid, st in (("ep2-abc/c5", "running"), ("ep3-x/c1", "succeeded"), ("c1", "running"), ("teleop", "accepted")):
        assert ex.handle("robot/state", RobotState(stamp=3.2, q=[0.0] * 7,
                                                   command=CommandStatus(id=cid, state=st))) == []


def in_bowl(scenario, tap: Tap) -> tuple[bool, str]:
    """The scenario's success check on the simulator's ground truth (first and last sim/state)."""
    return evaluate(scenario.success[0], tap.first_sim, tap.last_sim, tap.first_robot, tap.last_robot)


@pytest.mark.timeout(200)
def test_sigkill_the_simulator_while_it_carries(tmp_path, bus_config):
    """The simulator dies with the can in the gripper, mid-motion. What a user expects of a robot
    whose driver restarts: the world does not jump back. The restarted sim carries on from its last
    snapshot (clock, objects, grasp), reports the interrupted command failed, and the executor (which
    did not die) re-plans from there: the can still ends in the bowl, the intent runs once."""
    rng = random.Random(SEED)
    scenario, compose, _ = crash_compose(tmp_path, SEED, speed=3.0, script=None, loop=False)
    with live_pipeline(compose, compose.select(), bus_config) as (runner, tap, log):
        carrying = lambda: tap.executing() and tap.last_robot.holding == "can"  # noqa: E731
        assert wait_for(carrying, 90), "the arm never carried the can:\n" + story(tap, log)
        time.sleep(rng.uniform(0.0, 0.3))
        fault = kill_and_wait(runner, tap, "sim_robot", log)
        assert wait_for(lambda: tap.intents and ended(tap, tap.intents[0].id), 90), story(tap, log)
        time.sleep(0.5)
    back = fault["killed_at"] + 0.2          # messages the old process had in flight are in by then
    before = [m for t, m in tap.sims if t <= fault["killed_at"]][-1]
    after = next(m for t, m in tap.sims if t > back)
    robot_after = next(m for t, m in tap.robots if t > back)
    can = lambda st: next(b.pose.position for b in st.bodies if b.name == "can")  # noqa: E731
    jump = float(sum((a - b) ** 2 for a, b in zip(can(after), can(before))) ** 0.5)
    # the restarted clock carries on from the last snapshot (every 0.1 sim s): never back to 0, nor back
    # by more than a snapshot (how far ahead the first state after `back` is depends on load, not judged)
    resumed_from = min(m.stamp for t, m in tap.sims if t > fault["killed_at"])
    assert resumed_from >= before.stamp - 0.2, (before.stamp, resumed_from)
    # the can is where the snapshot left it, moved at most as far as the arm may carry it in the sim time
    # between the two states (a sim restarted from scratch would have it back on the table, not grasped)
    allowed = 0.03 + SimRobotConfig().max_ee_speed * abs(after.stamp - before.stamp)
    assert after.grasped == "can" and jump < allowed, (after.grasped, jump, allowed, before.stamp, after.stamp)
    # in flight when it died: sent before the kill and not seen finished (the newest one may have been
    # accepted a moment before the kill with its state still on the way, so the last state seen is not it)
    finished = {m.command.id for t, m in tap.robots
                if t <= fault["killed_at"] and m.command and m.command.state not in ("accepted", "running")}
    in_flight = [c.id for t, c in tap.commands if t <= fault["killed_at"] and c.id not in finished]
    if in_flight:
        cmd = robot_after.command
        assert cmd.state == "failed" and cmd.id in in_flight, (cmd, in_flight)
        assert cmd.reason == f"robot restarted during {cmd.id}: interrupted"
    by_intent = commands_by_intent(tap)
    assert len(tap.intents) == 1 and list(by_intent) == [tap.intents[0].id], [i.id for i in tap.intents]
    iid = tap.intents[0].id
    assert tap.status[iid].state == "succeeded", tap.status[iid]
    assert not any(m.command and m.command.state == "rejected" for _, m in tap.robots), "a command was refused"
    ok, detail = in_bowl(scenario, tap)
    assert ok, detail
    resent = [c.id for t, c in by_intent[iid] if t > fault["killed_at"]]
    print(f"FIGURE crash sim_robot faults_injected=1 survived=1 restart_s={fault['restart_s']:.2f} "
          f"clock {before.stamp:.2f}->{after.stamp:.2f} s can_jump_m={jump:.4f} grasp_kept={after.grasped == 'can'} "
          f"interrupted={cmd.id if cmd.state in ('accepted', 'running') else None} commands_after_restart={len(resent)} "
          f"intents=1 result={tap.status[iid].state} duplicate_commands=0 ({detail})")


@pytest.mark.timeout(200)
def test_sigkill_the_hand_source_mid_sentence(tmp_path, bus_config):
    """The operator's hand source dies while the hand is in view, the sentence half made. It is
    restarted and its operator performs the sentence again from the top; the fuser drops the
    half-seen sentence (never fuses it into a broken one); the one intent runs once."""
    rng = random.Random(SEED)
    scenario, compose, _ = crash_compose(tmp_path, SEED, speed=3.0, script=None, loop=False)
    with live_pipeline(compose, compose.select(), bus_config) as (runner, tap, log):
        half = lambda: any(s.state == "building" and s.action for _, s in tap.sentences)  # noqa: E731
        assert wait_for(half, 90), "no sentence ever got its action gesture:\n" + story(tap, log)
        time.sleep(rng.uniform(0.0, 0.3))
        episode = next(s.episode_id for _, s in tap.sentences if s.state == "building" and s.action)
        fault = kill_and_wait(runner, tap, "hand_source", log)
        assert wait_for(lambda: tap.intents and ended(tap, tap.intents[-1].id), 90), story(tap, log)
        time.sleep(0.5)
    seqs_before = [q for t, q in tap.frame_seqs if t <= fault["killed_at"]]
    seqs_after = [q for t, q in tap.frame_seqs if t > fault["killed_at"] + 0.1]
    assert seqs_after and seqs_after[0] < seqs_before[-1], "frames did not come from a new operator"
    half_seen = [s for _, s in tap.sentences if s.episode_id == episode]
    assert half_seen[-1].state != "complete", half_seen[-1]
    assert all(i.episode_id != episode for i in tap.intents), "the half-seen sentence became an intent"
    by_intent = commands_by_intent(tap)
    assert len(tap.intents) == 1, [(i.id, i.action, i.objects) for i in tap.intents]
    intent = tap.intents[0]
    assert (intent.action, intent.objects) == ("put", ["can", "bowl"]) and tap.status[intent.id].state == "succeeded"
    assert list(by_intent) == [intent.id]
    ok, detail = in_bowl(scenario, tap)
    assert ok, detail
    print(f"FIGURE crash hand_source faults_injected=1 survived=1 restart_s={fault['restart_s']:.2f} "
          f"half_sentence=episode {episode} {half_seen[-1].state}: {half_seen[-1].refusal} "
          f"intents={[(i.action, i.objects, tap.status[i.id].state) for i in tap.intents]} duplicate_commands=0 ({detail})")
