"""The registry of topics: every key expression under one namespace, and its message type.

A key is ``<namespace>/<topic>`` (default namespace ``gb``); health tokens are
``@<namespace>/health/<service>`` (a verbatim ``@`` chunk, so ``gb/**`` subscribers never see them).
"""
from __future__ import annotations

import re

from .bt import BtStatus
from .calibration import CalibrationPrompt
from .camera import CameraImage
from .gesture import DynamicGesture, StaticGesture
from .hand import HandFrame
from .intent import Deixis, Feedback, Intent, Sentence
from .robot import RobotCommand, RobotState, RobotTeleop, StopRequest
from .replay import InputLog
from .scene import SceneObjects, SimGeometry, SimLinks, SimState

DEFAULT_NAMESPACE = "gb"
INPUT_LOG = "input_log"  # the topic of every service's input log (schemas/replay.py)

TOPICS: dict[str, type] = {
    "hand/frame": HandFrame,
    "camera/image": CameraImage,
    "gesture/static": StaticGesture,
    "gesture/dynamic": DynamicGesture,
    "scene/objects": SceneObjects,
    "deixis": Deixis,
    "sentence": Sentence,
    "intent": Intent,
    "feedback": Feedback,
    "bt/status": BtStatus,
    "robot/cmd": RobotCommand,
    "robot/state": RobotState,
    "robot/teleop": RobotTeleop,
    "robot/stop": StopRequest,
    "sim/state": SimState,
    "sim/geometry": SimGeometry,
    "sim/links": SimLinks,
    "calibration/prompt": CalibrationPrompt,
    INPUT_LOG: InputLog,
}

# Topics that must never wait behind bulk traffic: stops, and the commands in their order with them
# (a command sent before a stop must not arrive after it). runtime/bus.py sends them at Zenoh's
# real-time priority, unbatched; a node's answer to a stop goes the same way (``Bus.put(urgent=)``).
REAL_TIME_TOPICS = frozenset({"robot/cmd", "robot/stop"})

# The largest payload each key may carry (bytes), checked before decoding. A two-hand frame is
# ~3.3 kB, a 20-object scene ~6 kB; the margins allow many hands, objects and tree nodes, while a
# payload that could only be an attack is refused without being read.
MAX_PAYLOAD_BYTES: dict[str, int] = {
    "hand/frame": 64 << 10,
    "camera/image": 512 << 10,          # a JPEG of image_width px (480: ~30 kB; 1280 wide: ~150 kB)
    "gesture/static": 16 << 10,
    "gesture/dynamic": 16 << 10,
    "scene/objects": 256 << 10,
    "deixis": 64 << 10,
    "sentence": 64 << 10,
    "intent": 64 << 10,
    "feedback": 16 << 10,
    "bt/status": 256 << 10,
    "robot/cmd": 16 << 10,
    "robot/state": 16 << 10,
    "robot/teleop": 4 << 10,
    "robot/stop": 4 << 10,
    "sim/state": 256 << 10,
    "sim/geometry": 256 << 10,         # ~40 geoms of the arm and a scene: ~10 kB
    "sim/links": 16 << 10,             # 11 link poses: ~1 kB
    "calibration/prompt": 16 << 10,    # a line of text and a few numbers: ~0.3 kB
    INPUT_LOG: 1 << 20,                 # a batch of a node's consumed inputs, or its start record
}

_NAMESPACE_RE = re.compile(r"^[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*$")


def check_namespace(namespace: str) -> str:
    """Return ``namespace`` or raise ValueError saying why it cannot prefix key expressions."""
    if not _NAMESPACE_RE.match(namespace):
        raise ValueError(f"namespace {namespace!r} must be slash-separated chunks of [A-Za-z0-9_-]")
    return namespace


def key(topic: str, namespace: str = DEFAULT_NAMESPACE) -> str:
    """The key expression of a registered topic."""
    if topic not in TOPICS:
        raise KeyError(f"unknown topic {topic!r}; known: {', '.join(TOPICS)}")
    return f"{namespace}/{topic}"


def input_log_topic(service: str) -> str:
    """Each service's input log has a key of its own (``<ns>/input_log/<service>``), so access
    control can grant each service its own, as it does its health token."""
    return f"{INPUT_LOG}/{service}"


def topic_of(key_expr: str, namespace: str = DEFAULT_NAMESPACE) -> str | None:
    """The topic of a concrete key, or None when it is outside the namespace or unregistered
    (``<ns>/input_log/<service>`` is topic ``input_log``)."""
    prefix = namespace + "/"
    if not key_expr.startswith(prefix):
        return None
    topic = key_expr[len(prefix):]
    if topic.startswith(INPUT_LOG + "/") and "/" not in topic[len(INPUT_LOG) + 1:]:
        return INPUT_LOG
    return topic if topic in TOPICS else None


def health_key(service: str, namespace: str = DEFAULT_NAMESPACE) -> str:
    """Liveliness token key of a service."""
    return f"@{namespace}/health/{service}"
