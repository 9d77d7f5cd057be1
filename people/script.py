"""The simulated operator's script: gesture sentences as text or YAML.

Text form: steps separated by ``;``, sentences (episodes) by ``|`` or a ``leave`` step. Each
sentence starts with the hand entering the field and ends with it leaving (no hands) for a gap.

    point mug; grab | swipe left | pinch 0.05; roll 90; wait 1; leave

Steps (``key=value`` options may follow any step: ``hold=1.2``, ``error=2`` deg, ``gap=1.5`` s):
  point TARGET        TARGET = an object id from scene/objects, or a world point ``x,y,z`` (m)
  grab | two | three | four | five | thumbsup ...   hold a static gesture of the domain catalogue (``hold`` s)
  stop                the stop sign: open hand raised, palm toward the robot
  offer [X,Y,Z]       the open hand held out palm up at a world point (m; default: just above
                      where the hand rests), to be handed something; the steps after it (grab to
                      take the thing) keep the hand there, palm up
  pinch [WIDTH]       pinch shape with the thumb-index tip distance WIDTH m (default 0.01)
  swipe left|right|up|down   (a dynamic gesture of the catalogue: swipe_<direction>)
  roll DEG            rotate the hand about its direction by DEG (positive: counter-clockwise
                      seen from behind the hand, i.e. right-hand rule about the direction)
  tap | shake | circle | v | zigzag | square | triangle | wave | push   other motions
  wait SECONDS        keep the current pose
  hand left|right     which hand performs the following sentences
  leave [GAP]         the hand leaves; the episode ends (GAP s without hands, default config)

YAML form: a list whose items are sentences (lists of steps) or steps; a step is a string as
above or a mapping ``{step: point, target: mug, hold: 1.0}`` (``gesture:`` is accepted for
``step:``); the string ``leave`` or ``|`` separates sentences in a flat list.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import yaml

from schemas.gesture import DYNAMIC_GESTURES, STATIC_GESTURES

STATIC_STEPS = STATIC_GESTURES + ("stop",)  # the stop sign: an open hand raised, palm toward the robot
MOTION_STEPS = ("tap", "shake", "circle", "v", "zigzag", "square", "triangle", "wave", "push")
SWIPE_DIRS = tuple(name.removeprefix("swipe_") for name in DYNAMIC_GESTURES)


class ScriptError(ValueError):
    """A script that cannot be performed; the message names the step."""


@dataclass
class Step:
    kind: str                    # static gesture name, "swipe", "roll", "wait", "motion", "hand"
    arg: object = None           # target, width, direction, degrees, seconds, motion or side
    opts: dict = field(default_factory=dict)


Sentence = list[Step]


def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ScriptError(f"{what}: expected a number, got {text!r}") from None


def _world_point(text: str, what: str) -> tuple[float, float, float]:
    xyz = [_number(c, what) for c in text.split(",")]
    if len(xyz) != 3:
        raise ScriptError(f"{what} {text!r}: a world point is x,y,z")
    return tuple(xyz)


def parse_step(text: str) -> Step | None:
    """One step from text (None for a sentence boundary)."""
    words = text.split()
    if not words:
        raise ScriptError("empty step")
    opts, args = {}, []
    for w in words[1:]:
        if "=" in w:
            k, v = w.split("=", 1)
            opts[k] = yaml.safe_load(v)
        else:
            args.append(w)
    head = words[0].lower()
    if head in ("leave", "|"):
        if args:
            opts.setdefault("gap", _number(args[0], "leave"))
        return Step("leave", None, opts)
    if head == "point":
        if not args:
            return Step("point", None, opts)
        target = " ".join(args)
        return Step("point", _world_point(target, "point") if "," in target else target, opts)
    if head == "offer":
        return Step("offer", _world_point(" ".join(args), "offer") if args else None, opts)
    if head == "pinch":
        return Step("pinch", _number(args[0], "pinch width") if args else 0.01, opts)
    if head in STATIC_STEPS:
        if args:
            opts.setdefault("hold", _number(args[0], head))
        return Step(head, None, opts)
    if head == "swipe":
        if not args or args[0].lower() not in SWIPE_DIRS:
            raise ScriptError(f"swipe needs a direction: {', '.join(SWIPE_DIRS)}")
        return Step("swipe", f"swipe_{args[0].lower()}", opts)
    if head == "roll":
        if not args:
            raise ScriptError("roll needs an angle in degrees")
        return Step("roll", _number(args[0], "roll"), opts)
    if head == "wait":
        return Step("wait", _number(args[0], "wait") if args else 1.0, opts)
    if head == "hand":
        if not args or args[0] not in ("left", "right"):
            raise ScriptError("hand needs left or right")
        return Step("hand", args[0], opts)
    if head in MOTION_STEPS:
        return Step("motion", head, opts)
    raise ScriptError(f"unknown step {words[0]!r}")


def _split(steps: list[Step | None]) -> list[Sentence]:
    sentences, cur = [], []
    for s in steps:
        if s is None or s.kind == "leave":
            if s is not None:
                cur.append(s)
            if cur:
                sentences.append(cur)
            cur = []
        else:
            cur.append(s)
    if cur:
        sentences.append(cur)
    for sent in sentences:
        if sent[-1].kind != "leave":
            sent.append(Step("leave"))
    return sentences


def parse_text(text: str) -> list[Sentence]:
    steps: list[Step | None] = []
    for n, chunk in enumerate(text.replace("\n", "|").split("|")):
        if n:
            steps.append(None)
        for part in chunk.split(";"):
            part = part.split("#", 1)[0].strip()
            if part:
                steps.append(parse_step(part))
    return _split(steps)


def _step_from_item(item) -> Step | None:
    if isinstance(item, str):
        return None if item.strip() == "|" else parse_step(item)
    if isinstance(item, dict):
        item = dict(item)
        head = str(item.pop("step", item.pop("gesture", ""))).strip()
        arg = item.pop("target", item.pop("width", item.pop("direction", item.pop("angle", item.pop("seconds", None)))))
        text = head if arg is None else f"{head} {','.join(map(str, arg)) if isinstance(arg, (list, tuple)) else arg}"
        step = parse_step(text)
        step.opts.update(item)
        return step
    raise ScriptError(f"cannot read script item {item!r}")


def parse_yaml(data) -> list[Sentence]:
    if isinstance(data, str):
        data = yaml.safe_load(data)
    if not isinstance(data, list):
        raise ScriptError("a YAML script is a list of sentences or steps")
    steps: list[Step | None] = []
    for item in data:
        if isinstance(item, list):
            steps.append(None)
            steps.extend(_step_from_item(i) for i in item)
            steps.append(None)
        else:
            steps.append(_step_from_item(item))
    return _split(steps)


def parse(text: str) -> list[Sentence]:
    """Text or YAML (a YAML list) script."""
    stripped = text.lstrip()
    if stripped.startswith("-") or stripped.startswith("["):
        return parse_yaml(text)
    return parse_text(text)
