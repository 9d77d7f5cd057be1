"""Small deterministic nodes standing in for the real pipeline in record/replay tests.

    t_classify : hand/frame     -> gesture/static   (one per frame, probabilities from the palm)
    t_fuse     : gesture/static -> intent           (every 5th frame)
    t_ticker   : ticks on sim/state -> robot/teleop (a sim-clocked source)
    t_join     : hand/frame + the latest sim/state -> robot/teleop (depends on their interleaving)

Run one as a service: ``python -m tests.nodes_for_tests t_classify [--set k=v]``.
"""
from __future__ import annotations

import math
import sys

import msgspec

from runtime.node import Node, on
from schemas import HandGesture, Intent, RobotTeleop, StaticGesture


class Config(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    gain: float = 1.0
    every: int = 5


class Classify(Node):
    name = "t_classify"
    publishes = ("gesture/static",)

    def __init__(self, config: Config) -> None:
        self.config = config
        self.count = 0

    @on("hand/frame")
    def frame(self, msg):
        self.count += 1
        hands = []
        for h in msg.hands:
            z = h.palm_position[1] * self.config.gain
            p = 1.0 / (1.0 + math.exp(-20.0 * (z - 0.22)))
            hands.append(HandGesture(side=h.side, label="five" if p > 0.5 else "none",
                                     confidence=max(p, 1 - p), probabilities={"five": p, "none": 1 - p}))
        return [("gesture/static", StaticGesture(stamp=msg.stamp, frame_seq=msg.seq, hands=hands))]


class Fuse(Node):
    name = "t_fuse"
    publishes = ("intent",)

    def __init__(self, config: Config) -> None:
        self.config = config
        self.seen = 0

    @on("gesture/static")
    def gesture(self, msg):
        self.seen += 1
        if self.seen % self.config.every:
            return []
        labels = [h.label for h in msg.hands]
        return [("intent", Intent(stamp=msg.stamp, id=f"i{self.seen}", action="pick", gestures=labels,
                                  confidence=sum(h.confidence for h in msg.hands) / max(1, len(msg.hands))))]


class Ticker(Node):
    name = "t_ticker"
    publishes = ("robot/teleop",)

    def __init__(self, config: Config) -> None:
        self.config = config
        self.seq = 0

    def tick(self, now: float):
        self.seq += 1
        return [("robot/teleop", RobotTeleop(stamp=now, seq=self.seq, yaw=math.sin(now) * self.config.gain))]


class Join(Node):
    """Pairs each hand frame with the latest sim state it has seen: its outputs depend on how the two
    keys interleave, as the fuser's do (its scene, robot state and gestures against each frame)."""

    name = "t_join"
    publishes = ("robot/teleop",)

    def __init__(self, config: Config) -> None:
        self.config = config
        self.sim_stamp = 0.0
        self.seq = 0

    @on("sim/state")
    def sim(self, msg):
        self.sim_stamp = msg.stamp
        return []

    @on("hand/frame")
    def frame(self, msg):
        self.seq += 1
        return [("robot/teleop", RobotTeleop(stamp=msg.stamp, seq=self.seq, yaw=self.sim_stamp * self.config.gain))]


NODES = {cls.name: (cls, Config) for cls in (Classify, Fuse, Ticker, Join)}

if __name__ == "__main__":
    from runtime.service import main

    node_cls, config_cls = NODES[sys.argv[1]]
    sys.exit(main(node_cls, config_cls, sys.argv[2:]))
