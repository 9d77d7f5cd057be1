"""A node publishes only what it declares: any other topic, or a message of the wrong type, is a
handler error (counted, logged, shown by ``gesturebot ps``), never sent."""
from __future__ import annotations

import logging

from runtime.codec import decode, encode
from runtime.node import Dispatcher, Node, on
from schemas import Feedback, Intent, SceneObjects
from schemas.examples import SAMPLES


class Echo(Node):
    """Answers a scene with whatever ``reply`` says: (topic, message) pairs, right or wrong."""

    name = "echo"
    publishes = ("intent",)

    def __init__(self) -> None:
        self.reply: list = []

    @on("scene/objects")
    def on_scene(self, msg: SceneObjects) -> list:
        return self.reply


def deliver(reply: list) -> tuple[Dispatcher, list]:
    d = Dispatcher(Echo(), clock="wall")
    d.node.reply = reply
    return d, d.deliver("scene/objects", encode(SAMPLES["scene/objects"]))


def test_a_declared_output_is_sent():
    d, out = deliver([("intent", SAMPLES["intent"])])
    assert [(t, decode(w, Intent)) for t, w in out] == [("intent", SAMPLES["intent"])]
    assert d.errors == {} and d.sent["intent"] == 1


def test_an_undeclared_topic_is_a_handler_error_and_not_sent(caplog):
    with caplog.at_level(logging.ERROR, "gesturebot"):
        d, out = deliver([("feedback", Feedback(text="hi")), ("intent", SAMPLES["intent"])])
    assert [t for t, _ in out] == ["intent"]  # the declared one still goes out
    assert d.errors == {"scene/objects": 1} and "feedback" not in d.sent
    assert "topic 'feedback', which it does not publish (it declares intent)" in d.stats()["last_error"]
    assert "echo: handler for scene/objects returned topic 'feedback'" in caplog.text


def test_a_message_of_the_wrong_type_is_a_handler_error_and_not_sent():
    d, out = deliver([("intent", Feedback(text="not an intent")), ("intent",)])
    assert out == [] and d.errors == {"scene/objects": 2}
    assert "not a (topic, message) pair" in d.last_error
    d, out = deliver([("intent", Feedback(text="not an intent"))])
    assert "returned a Feedback on intent, which carries Intent" in d.last_error
