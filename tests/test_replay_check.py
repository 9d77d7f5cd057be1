"""``replay --check`` on input logs, in-process: the recorder's order plays no part, a changed or
missing input is named, restart state is restored, a check that compared nothing fails, and bad
files or poisoned messages get one line each, never a traceback."""
from __future__ import annotations

from pathlib import Path

import pytest

from pipelines.bench.frames import hand_frame, sim_state
from pipelines.cli import main
from pipelines.engines.lockstep import Router
from pipelines.recording import Recording, describe, read
from pipelines.replay_check import first_difference, run_check
from runtime.codec import encode
from runtime.input_log import LoggedDispatcher
from runtime.run_state import restart_state, restored_state
from services.recorder.node import McapSink
from tests.nodes_for_tests import Classify, Config, Fuse, Join, Ticker

POISON = b"\x91" * 1000 + b"\xc0"  # msgpack: an array in an array... 1,000 deep


def toy_session(n: int = 40, poison: bool = False) -> list[tuple[str, bytes]]:
    """Messages of an in-process run of the toy nodes, each publishing its input log, in the
    order they were delivered (``poison``: one undecodable hand frame among the inputs)."""
    dispatchers = [LoggedDispatcher(cls(Config()), Config(), instance=f"{cls.name}-0")
                   for cls in (Classify, Fuse, Ticker, Join)]
    router = Router(dispatchers)
    seen: list[tuple[str, bytes]] = []
    for i in range(n):
        wire = [("sim/state", encode(sim_state(i, i * 0.01))), ("hand/frame", encode(hand_frame(i, i * 0.01)))]
        if poison and i == n // 2:
            wire.append(("hand/frame", POISON))
        router.route(wire, lambda t, p, _producer: seen.append((t, p)))
    for d in dispatchers:
        router.route(d.flush(end=True), lambda t, p, _producer: seen.append((t, p)))
    return seen


def write(path: Path, messages) -> Path:
    sink = McapSink(path, "gb", {"namespace": "gb"})
    for i, (topic, payload) in enumerate(messages):
        sink.put(f"gb/{topic}", payload, log_time_ns=10**9 + i * 10**6)
    sink.close()
    return path


def check(path: Path):
    rec = Recording(path)
    return run_check(list(rec), namespace="gb", truncated=rec.truncated)


def test_the_recorders_order_plays_no_part(tmp_path):
    """Regression: on a live bus the recorder hears keys in another interleaving than a node does
    (the first reported failure: intent_fuser's deixis #0 differed). Replayed in the recorder's
    order, t_join pairs frames with other sim states; fed its own order, it reproduces them."""
    messages = toy_session()
    # every sim state recorded after the hand frame that followed it in the nodes' order
    swapped = list(messages)
    for i in range(len(swapped) - 1):
        if swapped[i][0] == "sim/state" and swapped[i + 1][0] == "hand/frame":
            swapped[i], swapped[i + 1] = swapped[i + 1], swapped[i]
    assert swapped != messages
    report = check(write(tmp_path / "swapped.mcap", swapped))
    assert report.ok, [(n.service, n.divergence, n.failure) for n in report.nodes]
    assert {n.service: sum(n.compared.values()) for n in report.nodes} == {
        "t_classify": 40, "t_fuse": 8, "t_ticker": 40, "t_join": 40}


def test_an_input_the_recording_lacks_is_named(tmp_path):
    messages = toy_session()
    # the first gesture/static recorded with other bytes than t_fuse consumed: its digest finds nothing
    k = next(i for i, (t, _) in enumerate(messages) if t == "gesture/static")
    messages[k] = (messages[k][0], messages[k][1].replace(b"five", b"fivf").replace(b"none", b"nonf"))
    report = check(write(tmp_path / "changed.mcap", messages))
    fuse = next(n for n in report.nodes if n.service == "t_fuse")
    assert not report.ok
    assert "input #1 (gesture/static, digest" in fuse.failure and "is not in the recording" in fuse.failure
    classify = next(n for n in report.nodes if n.service == "t_classify")
    # what t_classify published is known by digest: its regenerated output matches that
    assert classify.ok and classify.by_digest == 1 and classify.compared["gesture/static"] == 39


def test_first_difference_names_the_path_and_both_values():
    a = {"hands": [{"palm": [0.1, 0.9836622104805315]}], "seq": 1}
    b = {"hands": [{"palm": [0.1, 0.983662210480522]}], "seq": 1}
    assert first_difference(a, b) == ("hands[0].palm[1]", 0.9836622104805315, 0.983662210480522)
    assert first_difference({"x": [1]}, {"x": [1, 2]}) == ("x[1]", "<absent>", 2)
    assert first_difference(a, a) is None


def test_a_restarted_lifetime_starts_from_its_restart_state(tmp_path, monkeypatch):
    monkeypatch.setenv("GB_STATE_DIR", str(tmp_path))
    monkeypatch.setenv("GB_RUN_ID", "run1")
    monkeypatch.setenv("GB_NAMESPACE", "gb")
    (tmp_path / "run1").mkdir()
    (tmp_path / "run1" / "gb-bt_executor.journal").write_text("start ep1\n")
    state = restart_state("bt_executor")
    assert state == {".journal": "start ep1\n"}
    monkeypatch.delenv("GB_RUN_ID")
    assert restart_state("bt_executor") is None
    from runtime.run_state import run_state_path

    with restored_state("bt_executor", state):
        path = run_state_path("bt_executor.journal")
        assert path.read_text() == "start ep1\n"
    assert not path.exists()
    with restored_state("bt_executor", None):
        assert run_state_path("bt_executor.journal") is None


def test_a_check_that_compared_nothing_fails(tmp_path, capsys):
    start = LoggedDispatcher(Ticker(Config()), Config(), source=True).flush()  # a start, no step
    path = write(tmp_path / "nothing.mcap", start + [("sim/state", encode(sim_state(0, 0.0)))])
    assert main(["replay", str(path), "--check"]) == 1
    assert "FAILED: no output compared" in capsys.readouterr().out


def test_poisoned_messages_are_reported_one_by_one(tmp_path, capsys):
    path = write(tmp_path / "poisoned.mcap", toy_session(poison=True))
    assert main(["replay", str(path), "--check"]) == 0  # refused live, refused again: no difference
    out = capsys.readouterr().out
    assert "undecodable: gb/hand/frame at " in out and "Traceback" not in out
    assert main(["export", "--json", str(path), str(tmp_path / "out.mcap")]) == 0
    err = capsys.readouterr().err
    assert err.count("undecodable message #") == 1 and "gb/hand/frame" in err
    poisoned = next(m for m in read(tmp_path / "out.mcap") if b"_undecodable" in m.payload)
    assert b"RecursionError" in poisoned.payload or b"ValidationError" in poisoned.payload
    assert "RecursionError" in describe(None, POISON)


@pytest.mark.parametrize("command", [["replay", "--check"], ["export", "--json"], ["view", "--save"]])
def test_bad_files_get_one_line_and_a_nonzero_exit(tmp_path, capsys, command):
    good = write(tmp_path / "good.mcap", toy_session(5))
    cases = {
        "missing.mcap": "no such file",
        "hello.txt": "not an MCAP file",
        "empty.mcap": "empty file",
        "cut.mcap": "no message in it",
    }
    (tmp_path / "hello.txt").write_text("hello")
    (tmp_path / "empty.mcap").write_bytes(b"")
    (tmp_path / "cut.mcap").write_bytes(good.read_bytes()[:200])  # the header and part of the metadata
    for name, problem in cases.items():
        target = [str(tmp_path / "out.x")] if command[0] != "replay" else []
        args = [command[0], *command[1:], *target, str(tmp_path / name)] if command[0] == "view" else \
            [*command, str(tmp_path / name), *target]
        rc = main(args)
        out, err = capsys.readouterr()
        lines = [line for line in (out + err).splitlines() if line.strip()]
        assert rc != 0 and len(lines) == 1 and problem in lines[0] and name in lines[0], (name, lines)


def test_a_data_file_that_changed_since_the_recording_is_named(tmp_path):
    import msgspec

    from runtime.codec import decode
    from schemas.replay import InputLog

    messages = toy_session(5)
    k = next(i for i, (t, _) in enumerate(messages) if t == "input_log/t_classify")
    log = decode(messages[k][1], InputLog)
    name = next(iter(log.start.data))
    log.start.data[name] = "0" * 16
    messages[k] = (messages[k][0], msgspec.msgpack.encode(log))
    report = check(write(tmp_path / "data.mcap", messages))
    assert report.ok and report.data_changes == [f"{name}: changed"]


def test_lifetimes_that_began_before_the_recording_are_not_checked(tmp_path, capsys):
    """``gesturebot record`` started beside a running system: the nodes' state at its start is
    unknown, so their lifetimes are listed as not checked, and a check of nothing fails."""
    from runtime.codec import decode
    from schemas.replay import InputLog

    messages = toy_session()
    starts = [i for i, (t, p) in enumerate(messages) if t.startswith("input_log/") and decode(p, InputLog).start]
    late = [m for i, m in enumerate(messages) if i > max(starts)]
    path = write(tmp_path / "late.mcap", late)
    assert main(["replay", str(path), "--check"]) == 1
    out = capsys.readouterr().out
    assert "not checked: lifetime 1: began before the recording" in out and "FAILED: no output compared" in out
