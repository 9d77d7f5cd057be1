"""The simulated gesture operator's use of the system's feedback: pacing by confirmation, re-aiming."""
from __future__ import annotations

import numpy as np

from people.operator import Operator
from people.script import parse


def _at(op: Operator, label: str, t: float = 0.0, step: float = 0.01) -> float:
    """Advance ``op`` until its current activity is ``label`` and the hand has arrived; the time."""
    while op.cur is None or op.cur.label != label or t < getattr(op.cur, "arrive", op.cur.t0):
        op.state(t)
        t += step
    return t


def test_a_confirmed_gesture_is_left_a_reaction_time_later():
    op = Operator(parse("grab; point can"), seed=0, use_feedback=True, objects={"can": np.array([0.45, 0.0, 0.05])})
    t = _at(op, "grab")
    hold_end = op.cur.t1
    op.confirmed("pinch", set(), t)                       # another gesture taken: no effect
    assert op.cur.t1 == hold_end
    op.confirmed("grab", set(), t)
    assert op.cur.t1 == t + op.rt < hold_end
    t = _at(op, "point", t)
    point_end = op.cur.t1
    op.confirmed(None, {"bowl"}, t)                       # another object shown: keeps pointing
    assert op.cur.t1 == point_end
    op.confirmed(None, {"can"}, t)
    assert op.cur.t1 < point_end


def test_without_feedback_the_user_holds_its_own_time():
    op = Operator(parse("grab; point can"), seed=0, objects={"can": np.array([0.45, 0.0, 0.05])})
    t = _at(op, "grab")
    end = op.cur.t1
    op.confirmed("grab", set(), t)
    assert op.cur.t1 == end


def test_a_wrong_highlight_is_corrected_beyond_the_target_after_a_reaction_time():
    objects = {"can": np.array([0.45, 0.0, 0.05]), "cube": np.array([0.60, 0.0, 0.05])}
    op = Operator(parse("point can"), seed=1, use_feedback=True, objects=objects)
    t = _at(op, "point")
    first = op.cur
    op.feedback("cube", t)                                # wrong, but only just seen
    assert op.cur is first
    op.feedback("cube", t + op.rt + 0.01)                 # still wrong a reaction time later: re-aim
    assert op.cur is not first and op.pointing["corrections"] == 1
    shift = op.pointing["shift"]
    away = op.target_point("can") - op.target_point("cube")
    assert np.dot(shift, away) > 0                        # aims past the can, away from the cube
