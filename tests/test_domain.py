"""The domain catalogue (data/domain.yaml): loaded once, validated, every bad entry named."""
from __future__ import annotations

import msgspec
import pytest
import yaml

from runtime.codec import Rejected, decode, encode
from schemas.domain import DEFAULT_PATH, DomainError, domain, kinds_where, load_domain
from schemas.examples import SAMPLES
from schemas.keys import TOPICS


def write_catalogue(tmp_path, edit) -> str:
    data = yaml.safe_load(DEFAULT_PATH.read_text())
    edit(data)
    path = tmp_path / "domain.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def test_the_shipped_catalogue_loads_once_with_its_properties():
    d = domain()
    assert d is domain()
    assert d.kind("bowl").container.capacity == 2 and d.kind("drawer").fixed
    assert d.kind("drawer").drawer.travel == pytest.approx(0.16)
    assert set(kinds_where(container=True)) == {"bowl", "mug", "cup", "drawer"}
    assert kinds_where(graspable=False) == ("bead",)
    assert d.static_gestures[:3] == ("grab", "pinch", "point") and "swipe_left" in d.dynamic_gestures
    assert d.swipe_direction("swipe_left") == (-1.0, 0.0, 0.0)
    assert d.gesture_color("none") == (150, 150, 150) and d.gesture_color("stop") is None


def test_an_unknown_kind_or_property_is_named():
    with pytest.raises(DomainError, match="unknown object kind 'spoon'.*bowl"):
        domain().kind("spoon")
    with pytest.raises(DomainError, match="no property 'shiny'"):
        kinds_where(shiny=True)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["kinds"]["mug"]["container"].update(capacity=0), r"kinds\.mug: .*capacity"),
    (lambda d: d["kinds"]["cube"].update(mass="heavy"), r"kinds\.cube: .*mass"),
    (lambda d: d["kinds"]["bowl"].update(shape="tray"), r"kinds\.bowl: shape tray needs `drawer`"),
    (lambda d: d["kinds"]["cup"].pop("container"), r"kinds\.cup: shape vessel is hollow"),
    (lambda d: d["kinds"]["cube"].update(sparkle=True), r"kinds\.cube: .*unknown field `sparkle`"),
    (lambda d: d["gestures"]["dynamic"]["swipe_up"].pop("direction"), r"gestures\.dynamic\.swipe_up: .*direction"),
    (lambda d: d["gestures"]["static"].update(swipe_up={"color": [1, 2, 3]}), "swipe_up is both static and dynamic"),
    (lambda d: d["gestures"]["static"].update({"Bad Name": {"color": [1, 2, 3]}}), "Bad Name"),
])
def test_a_bad_entry_is_refused_naming_it(tmp_path, edit, message):
    with pytest.raises(DomainError, match=message):
        load_domain(write_catalogue(tmp_path, edit))


def test_words_on_the_wire_come_from_the_catalogue():
    """A scene object of a kind the catalogue lacks, or a gesture it does not define, is refused."""
    scene = msgspec.to_builtins(SAMPLES["scene/objects"])
    scene["objects"][0]["kind"] = "spoon"
    with pytest.raises(Rejected, match="spoon"):
        decode(msgspec.msgpack.encode(scene), TOPICS["scene/objects"])
    static = msgspec.to_builtins(SAMPLES["gesture/static"])
    static["hands"][0]["label"] = "wave"
    with pytest.raises(Rejected, match="wave"):
        decode(msgspec.msgpack.encode(static), TOPICS["gesture/static"])
    dynamic = msgspec.to_builtins(SAMPLES["gesture/dynamic"])
    dynamic["label"] = "grab"  # a static gesture is no swipe
    with pytest.raises(Rejected, match="grab"):
        decode(msgspec.msgpack.encode(dynamic), TOPICS["gesture/dynamic"])
    assert decode(encode(SAMPLES["scene/objects"]), TOPICS["scene/objects"]) == SAMPLES["scene/objects"]
