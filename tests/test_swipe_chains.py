"""Continuous motion in the swipe learning set (pipelines/training/chains.py): each real subject's
recordings joined back to back, learned from like augmented copies, and the held subjects' chains
scored by the Sequences' rule."""
import numpy as np

from people.motion import Style, demo_trajectory
from pipelines.evaluation.dynamic import PAD_S
from pipelines.training.chains import CHAIN, TRANSITION_MPS, cross_validated_chains, detections, join, subject_chains
from pipelines.training.dynamic import PARAMS, Recording, Rows, candidate_rows
from services.swipe_detector.strokes import CONTEXT_FEATURES
from services.swipe_detector.trees import NEVER, BoostedTrees


def _rec(label, subject="s1", source="SHREC17", n=30, start=(0.0, 0.0, 0.0), augmented=False):
    pos = np.asarray(start) + np.cumsum(np.full((n, 3), 0.002), axis=0)
    return Recording(pos, 30.0, label, source, subject, augmented=augmented)


def test_a_chain_moves_between_its_recordings_without_a_rest_and_knows_what_each_part_is():
    a, b = _rec("grab", n=30), _rec("swipe_left", n=20, start=(0.2, 0.0, 0.0))
    c = join([a, b], np.random.default_rng(0))
    gap = a.pos[-1] - b.pos[0]
    assert np.allclose(c.pos[:30], a.pos) and np.allclose(c.pos[-20:], b.pos)     # each where it was recorded
    between = c.pos[29:len(c.pos) - 19]                     # a's last sample, the move, b's first
    step = np.linalg.norm(np.diff(between, axis=0), axis=1)
    speed = np.linalg.norm(gap) / ((len(between) - 1) / 30.0)
    assert step.min() > 0 and TRANSITION_MPS[0] - 0.02 <= speed <= TRANSITION_MPS[1] + 0.02   # moving all along
    start = (len(c.pos) - 20) / 30.0
    assert c.parts == [("grab", 0.0, 29 / 30), ("swipe_left", start, start + 19 / 30)]
    assert (c.label, c.span, c.augmented, c.subject) == ("swipe_left", (start, start + 19 / 30), True, "s1")
    only_others = join([a, a], np.random.default_rng(0))
    assert only_others.label == CHAIN and only_others.span is None


def test_chains_hold_one_subject_at_most_one_swipe_and_every_original_once():
    recs = [_rec(lab, subject=w) for w in ("s1", "s2") for lab in ["swipe_up"] * 3 + ["grab"] * 5]
    recs += [_rec("grab", subject="s1", augmented=True), _rec("grab", subject="op", source="operator")]
    chains = subject_chains(recs)
    assert all(sum(g.startswith("swipe") for g, _, _ in c.parts) <= 1 for c in chains)
    assert sorted((c.subject, len(c.parts)) for c in chains) == [("s1", 2), ("s1", 3), ("s1", 3),
                                                                 ("s2", 2), ("s2", 3), ("s2", 3)]
    assert all(c.parts[1][0] == "swipe_up" for c in chains)  # the swipe in the middle, others around it
    assert sum(len(c.parts) for c in chains) == 16          # the 16 originals of the real set, once each
    assert {c.source for c in chains} == {"SHREC17"}        # augmented copies and simulated people are not chained


def test_a_swipe_in_a_chain_is_judged_in_its_own_span():
    # the clocks line up: the chain's swipe candidate is the generated swipe's own stroke, judged after it ended
    rng = np.random.default_rng(3)
    style = Style.sample(rng)
    parts, spans = [], {}
    for k in ("tap", "swipe_right", "grab"):
        _, pos, s0, s1 = demo_trajectory(k, rng, style, fps=60.0)
        parts.append(Recording(pos, 60.0, k, "SHREC17", "s1"))
        spans[k] = (s0, s1)
    chain = join(parts, rng)
    rows = candidate_rows(chain)
    _, a, _ = chain.parts[1]
    s0, s1 = (a + s + PAD_S for s in spans["swipe_right"])          # the swipe's motion, the node's clock
    (t0, t1), = rows.spans[rows.positive]
    assert abs(t0 - s0) < 0.15 and abs(t1 - s1) < 0.15, (s0, s1, rows.spans)
    assert all(t1 <= at for (t0, t1), at in zip(rows.spans, rows.judged_at))


class _Fixed:
    """A judge giving each candidate a set probability."""

    def __init__(self, p):
        self.p = np.asarray(p, float)

    def batch(self, labels, features):
        return self.p


def test_detections_fire_as_the_node_does():
    spans = np.array([(1.0, 1.4), (1.1, 1.5), (3.0, 3.3), (5.0, 5.2)]) + PAD_S
    rows = Rows(np.zeros((4, len(CONTEXT_FEATURES))), ["swipe_left", "swipe_left", "swipe_up", "swipe_down"],
                np.zeros(4, bool), spans, np.array([2.0, 2.1, 4.0, 6.0]) + PAD_S)
    # the second overlaps the first, fired: its twin never fires; the last is under p_fire
    out = detections(_Fixed([0.9, 0.95, PARAMS.p_fire, PARAMS.p_fire - 0.01]), rows, PARAMS)
    assert [(lab, round(t, 6), round(s, 6)) for lab, t, s in out] == [("swipe_left", 2.0, 1.0), ("swipe_up", 4.0, 3.0)]


def _constant(log_odds):
    n = len(CONTEXT_FEATURES)
    return BoostedTrees(depth=1, base=log_odds, feature=[[0]], threshold=[[NEVER]], value=[[0.0, 0.0]],
                        mu=[0.0] * n, sd=[1.0] * n)


def test_each_chain_is_scored_by_the_fold_trees_that_never_saw_their_subject():
    recs = [_rec("grab", subject="s1"), _rec("grab", subject="s2")]
    chains = [join([_rec("grab", subject=w), _rec("swipe_up", subject=w)], np.random.default_rng(0)) for w in ("s1", "s2")]
    rows = [Rows(np.zeros((1, len(CONTEXT_FEATURES))), ["swipe_up"], np.zeros(1, bool),
                 np.array([(c.parts[1][1] + PAD_S, c.parts[1][2] + PAD_S)]), np.array([c.parts[1][2] + 0.7 + PAD_S]))
            for c in chains]
    fold = np.array([1, 0])                                 # s1 is held out of fold 1's trees, s2 of fold 0's
    r = cross_validated_chains(recs, fold, chains, rows, [_constant(-9.0), _constant(9.0)], PARAMS)["SHREC17"]
    assert r["subjects"]["s1"]["balanced_accuracy"] == 1.0      # fold 1's trees fire on everything
    assert r["subjects"]["s2"]["balanced_accuracy"] == 0.0      # fold 0's never does
    assert r["all"]["n_swipes"] == {"swipe_up": 2} and r["chains"] == 2 and r["all"]["n_other_gestures"] == 2
