"""What every scenario harness sees of a run, and how a run is judged: one ``Watch`` of the bus
(fed by the lock-step loop's tap or by a live Zenoh subscriber) and one ``judge`` that scores the
scenario's success checks on the simulator's ground truth."""
from __future__ import annotations

import threading
from typing import Callable, Optional

import msgspec

from pipelines.scenarios import Scenario, evaluate
from runtime.codec import Rejected, decode
from runtime.geometry import in_world
from schemas import INTENT_ENDED, BtStatus, Intent, RobotState, SimState
from schemas.keys import TOPICS

WATCHED = ("intent", "bt/status", "hand/frame", "robot/state", "sim/state", "feedback", "sentence",
           "gesture/dynamic")
TRACE_LINES = 200  # what a failed run's message shows of the pipeline's story (the first lines kept)


class Outcome(msgspec.Struct, kw_only=True):
    scenario: str
    seed: int
    success: bool
    checks: list[tuple[str, bool, str]]
    completion_s: float  # sim time from the operator's first frame to the task's end
    user_s: float  # sim time the operator spent gesturing
    intents: list[str]
    results: list[str]
    wall_s: float
    sim_wall_s: float = 0.0  # of wall_s, the simulator's: advancing the world (sim_robot's wall_s)
    world_wall_s: float = 0.0  # of sim_wall_s, the backend's steps alone (physics or kinematics)
    reason: str = ""
    trace: list[str] = []  # the pipeline's story: swipes, sentence changes, feedback, intents, results

    def story(self) -> str:
        """What went wrong and what the pipeline did: a failed run's message."""
        failed = [f"{check}: {detail}" for check, ok, detail in self.checks if not ok]
        return "\n".join([f"{self.scenario} (seed {self.seed}): {self.reason or failed}; intents {self.intents} "
                          f"-> {self.results}", *self.trace])


class Watch:
    """Intents, executor results, the operator's hand and the world, as a bus client sees them.

    Called as ``watch(sim_time, topic, payload)`` (a closed loop's tap, which also passes every
    message to ``sink``, a recorder) or ``watch.on(topic, payload)`` (a live subscriber's callback,
    from any thread). ``echo`` gets a line per intent, feedback, plan step and result."""

    def __init__(self, echo: Optional[Callable[[str], None]] = None,
                 sink: Optional[Callable[[float, str, bytes], None]] = None) -> None:
        self.echo = echo
        self.sink = sink
        self.lock = threading.Lock()
        self.first_sim: Optional[SimState] = None
        self.last_sim: Optional[SimState] = None
        self.first_robot: Optional[RobotState] = None
        self.last_robot: Optional[RobotState] = None
        self.intents: list[Intent] = []
        self.status: dict[str, BtStatus] = {}
        self.first_hand: Optional[float] = None
        self.last_hand: Optional[float] = None
        self._plan_len: dict[str, int] = {}
        self.rejected = 0
        self.palm: Optional[tuple] = None  # the operator's palm in the world while in view
        self.palm_at_release: dict[str, tuple] = {}  # object -> the palm when the robot let go of it
        self.trace: list[str] = []
        self._sentence: Optional[tuple] = None

    def __call__(self, now: float, topic: str, payload: bytes) -> None:
        if self.sink is not None:
            self.sink(now, topic, payload)
        self.on(topic, payload, now)

    def on(self, topic: str, payload: bytes, now: Optional[float] = None) -> bool:
        """Take one message; False for one that is not watched, or not valid (counted in ``rejected``:
        anyone may put anything on a live bus, and an observer must not fall over on it)."""
        if topic not in WATCHED:
            return False
        try:
            msg = decode(payload, TOPICS[topic])
        except Rejected:
            with self.lock:
                self.rejected += 1
            return False
        with self.lock:
            self._take(topic, msg, now)
        return True

    def _take(self, topic: str, msg, now: Optional[float]) -> None:
        now = msg.stamp if now is None else now  # a live subscriber has only the message's own time
        if topic == "hand/frame":
            if bool(msg.hands) != (self.palm is not None):
                self._note(now, "hand in view" if msg.hands else "hand gone")
            self.palm = tuple(in_world(msg.sensor_pose, msg.hands[0].palm_position)) if msg.hands else None
            if msg.hands:
                self.first_hand = self.first_hand if self.first_hand is not None else msg.stamp
                self.last_hand = msg.stamp
        elif topic == "robot/state":
            last = self.last_robot
            let_go = last.holding if last is not None and last.holding != msg.holding else None
            if let_go and self.palm is not None:
                self.palm_at_release[let_go] = self.palm
            self.last_robot = msg
            self.first_robot = self.first_robot or msg
        elif topic == "sim/state":
            self.last_sim = msg
            self.first_sim = self.first_sim or msg
        elif topic == "intent":
            self.intents.append(msg)
            self._say(now, f"intent {msg.action} {' '.join(msg.objects)} {dict(msg.params) or ''}".rstrip())
        elif topic == "feedback":
            self._say(now, f"{'!' if msg.level != 'info' else ' '} {msg.text}")
        elif topic == "sentence":
            filled = " ".join(f"{s.name}={'+'.join(s.objects) or s.value}" for s in msg.slots if s.filled)
            seen = (msg.episode_id, msg.state, msg.action, filled, tuple(msg.missing), msg.refusal)
            if seen != self._sentence:
                self._sentence = seen
                refused = f" refused: {msg.refusal}" if msg.refusal else ""
                self._note(now, f"sentence {msg.episode_id} {msg.state} {msg.action or '-'} [{filled}] "
                                f"missing {','.join(msg.missing) or '-'}{refused}")
        elif topic == "gesture/dynamic" and msg.label != "none":
            self._note(now, f"swipe {msg.side} {msg.label} {msg.confidence:.2f}")
        elif topic == "bt/status" and msg.intent_id:
            old = self.status.get(msg.intent_id)
            self.status[msg.intent_id] = msg
            if len(msg.plan) > self._plan_len.get(msg.intent_id, 0):
                self._plan_len[msg.intent_id] = len(msg.plan)
                self._say(now, f"  step: {msg.plan[-1]}")
            if msg.state in INTENT_ENDED and (old is None or old.state != msg.state):
                self._say(now, f"  {msg.state}{': ' + msg.reason if msg.reason else ''}")

    def _say(self, now: Optional[float], text: str) -> None:
        self._note(now, text)
        if self.echo:
            self.echo(f"[{now:7.2f}s] {text}" if now is not None else text)

    def _note(self, stamp: Optional[float], text: str) -> None:
        if len(self.trace) < TRACE_LINES:
            self.trace.append(f"[{stamp:7.2f}s] {text}" if stamp is not None else text)

    def user_intents(self) -> list[Intent]:
        """The operator's intents (a scenario's setup intents are not the user's)."""
        return [i for i in self.intents if not i.id.startswith("setup")]

    def ended(self, intents: Optional[list[Intent]] = None) -> bool:
        """Every one of ``intents`` (default: the user's) has a final result."""
        return all(i.id in self.status and self.status[i.id].state in INTENT_ENDED
                   for i in (self.user_intents() if intents is None else intents))

    def done(self, quiet_s: float = 2.0) -> bool:
        """An intent has ended and the operator's hand has been gone a while (a live run's end)."""
        with self.lock:
            if not self.intents or self.last_sim is None or self.last_hand is None:
                return False
            return self.ended(self.intents) and self.last_sim.stamp - self.last_hand > quiet_s


def judge(scenario: Scenario, seed: int, watch: Watch, start: SimState, end: SimState,
          robot_start: Optional[RobotState], robot_end: Optional[RobotState], wall_s: float,
          problem: str = "", **figures: float) -> Outcome:
    """The scenario's success checks on the world at start and end, and the study's times."""
    checks = []
    for check in scenario.success:
        ok, detail = evaluate(check, start, end, robot_start, robot_end, watch.palm_at_release)
        checks.append((describe(check), ok, detail))
    user = watch.user_intents()
    t0 = watch.first_hand if watch.first_hand is not None else start.stamp
    done = max([watch.status[i.id].stamp for i in user if i.id in watch.status] + [t0])
    return Outcome(scenario=scenario.name, seed=seed, success=not problem and bool(user) and all(ok for _, ok, _ in checks),
                   checks=checks, completion_s=done - t0,
                   user_s=(watch.last_hand - watch.first_hand) if watch.first_hand is not None else 0.0,
                   intents=[f"{i.action} {' '.join(i.objects)}".strip() for i in user],
                   results=[watch.status[i.id].state if i.id in watch.status else "none" for i in user],
                   wall_s=wall_s, reason=problem, trace=list(watch.trace), **figures)


def describe(check) -> str:
    (key, value), = ((k, v) for k, v in msgspec.structs.asdict(check).items() if v is not None)
    return f"{key} {value}"
