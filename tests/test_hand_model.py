"""The kinematic hand, the operator node and hand_source's robustness."""
import numpy as np
import pytest

from schemas.hand import HandFrame
from people import hand_model as hm
from services.hand_source.node import HandSource, HandSourceConfig
from people.script import ScriptError, parse


def _ext(gesture, n=200, seed=0):
    rng = np.random.default_rng(seed)
    users = hm.sample_users(rng, n)
    return hm.finger_extension(hm.forward_local(users, hm.sample_shape(rng, gesture, n, users=users)))


def test_point_extends_index_only():
    # The pointing index may be bent as trackers report it (real Leap taps: straightness
    # 0.87-0.93), but it stays straighter than the curled fingers and than a fist's index.
    e = _ext("point")
    assert (e[:, 1] > 0.78).all() and np.median(e[:, 1]) > 0.93 and (e[:, 2:] < 0.92).all()
    assert (e[:, 1] > e[:, 2:].max(axis=1)).mean() > 0.9
    assert np.median(e[:, 1]) > np.percentile(_ext("grab")[:, 1], 99)


def test_shapes_match_their_definition():
    # Open hands may be relaxed: the outer fingers a little bent, never as far as a curled one.
    for open_hand in ("five", "four"):
        e = _ext(open_hand)
        assert (e[:, 1] > 0.93).all() and (e[:, 2:] > 0.82).all() and np.median(e[:, 1:]) > 0.96
    # A fist's index is curled; its other fingers from loosely to fully curled.
    e = _ext("grab")
    assert (e[:, 1] < 0.85).all() and (e[:, 2:] < 0.92).all() and np.median(e[:, 2:]) < 0.7


def test_thumb_does_not_tell_a_fist_from_a_pointing_hand():
    rng = np.random.default_rng(3)
    thumbs = {g: hm.sample_shape(rng, g, 4000)[:, 0] for g in ("grab", "point")}
    for q in (10, 50, 90):
        assert np.allclose(np.percentile(thumbs["grab"], q, axis=0), np.percentile(thumbs["point"], q, axis=0),
                           atol=np.radians(4.0))


def test_pinch_apertures_and_none_is_never_a_pinch():
    rng = np.random.default_rng(4)
    users = hm.sample_users(rng, 2000)
    gap = {}
    for g in ("pinch", "none"):
        J = hm.forward_local(users, hm.sample_shape(rng, g, 2000, users=users))
        gap[g] = np.linalg.norm(J[:, 0, 4] - J[:, 1, 4], axis=-1)
    assert np.percentile(gap["pinch"], 5) < 0.008 and np.percentile(gap["pinch"], 95) > 0.04
    assert gap["none"].min() >= hm.NONE_MIN_PINCH_GAP


def test_pinch_reaches_requested_width():
    rng = np.random.default_rng(1)
    users = hm.sample_users(rng, 100)
    for w in (0.01, 0.05):
        P = hm.sample_shape(rng, "pinch", 100, users=users, width=w)
        assert np.median(hm.pinch_error(users, P, w)) < 0.002


def test_left_hand_is_mirror_image():
    rng = np.random.default_rng(2)
    users = hm.sample_users(rng, 1)
    P = hm.sample_shape(rng, "three", 1)
    d, n, palm = np.array([[0, 0, -1.0]]), np.array([[0, -1.0, 0]]), np.array([[0, 0.2, 0]])
    r = hm.pose_hands(users, P, palm, d, n, np.array([1.0])).J
    l = hm.pose_hands(users, P, palm, d, n, np.array([-1.0])).J
    assert np.allclose(r[..., 0], -l[..., 0]) and np.allclose(r[..., 1:], l[..., 1:])
    assert r[0, 0, 4, 0] < 0  # right hand palm down, fingers away: thumb on the left


def test_script_grammar():
    s = parse("point mug; grab | swipe left; pinch 0.05 hold=1; roll 90; wait 1; leave")
    assert [len(x) for x in s] == [3, 5]
    assert s[1][1].arg == 0.05 and s[1][1].opts["hold"] == 1
    y = parse("- [point mug, grab]\n- [{step: swipe, direction: up}]\n")
    assert y[1][0].arg == "swipe_up"
    with pytest.raises(ScriptError):
        parse("jump")


def _run(node, until, dt=0.01):
    out, t = [], 0.0
    while t < until:
        out += [m for _, m in node.tick(t)]
        t += dt
    return out


def test_operator_rate_and_episodes():
    node = HandSource(HandSourceConfig(script="five | grab", rate_hz=120, drop_rate=0.0, gap_s=0.8))
    frames = _run(node, 8.0)
    st = np.array([f.stamp for f in frames])
    assert abs(1 / np.median(np.diff(st)) - 120) < 1
    assert np.all(np.diff([f.seq for f in frames]) == 1)
    has = np.array([len(f.hands) > 0 for f in frames])
    changes = np.flatnonzero(np.diff(has.astype(int)))
    assert len(changes) >= 3          # enter, leave, enter (, leave)
    assert all(isinstance(f, HandFrame) for f in frames)


def test_a_looping_operator_keeps_performing_its_script():
    """`gesturebot up`'s default (loop=true): the hand enters again after the script's last
    sentence, for as long as the clock runs; without loop it stays away."""
    def entries(loop: bool) -> int:
        frames = _run(HandSource(HandSourceConfig(script="grab hold=0.5", gap_s=0.5, loop=loop, drop_rate=0.0)), 12.0)
        seen = [bool(f.hands) for f in frames]
        return int(seen[0]) + sum(1 for a, b in zip(seen, seen[1:]) if b and not a)

    assert entries(loop=False) == 1
    assert entries(loop=True) >= 4


def test_operator_points_at_target_with_small_error():
    from runtime.geometry import quat_to_matrix
    cfg = HandSourceConfig(script="point 0.55,0.2,0.0 hold=1.5", point_bias_deg=2.0, point_jitter_deg=0.5,
                           noise_mm=0.0, drop_rate=0.0)
    node = HandSource(cfg)
    frames = [f for f in _run(node, 3.0) if f.hands]
    pose = cfg.sensor_pose()
    R, t = quat_to_matrix(pose.orientation), np.array(pose.position)
    h = frames[-10].hands[0].fingers[1].bones
    knuckle, tip = R @ np.array(h[1].prev_joint) + t, R @ np.array(h[3].next_joint) + t
    ray = (tip - knuckle) / np.linalg.norm(tip - knuckle)
    want = np.array([0.55, 0.2, 0.0]) - tip
    ang = np.degrees(np.arccos(ray @ want / np.linalg.norm(want)))
    assert ang < 8.0


def test_hand_source_handles_bad_inputs():
    from runtime.node import Dispatcher
    node = HandSource(HandSourceConfig())
    d = Dispatcher(node)
    assert d.deliver("scene/objects", b"\x00garbage") == []
    assert d.deliver("deixis", b"") == []
    assert d.errors == {} and sum(d.rejected.values()) == 2
