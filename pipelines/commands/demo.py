"""``gesturebot demo``: the main job. Runs scenarios end to end (simulated operator -> hand frames
-> classifiers -> fuser -> executor -> simulated arm), prints a live trace and a results table,
records each run to MCAP, renders a video, and exits non-zero if any scenario fails."""
from __future__ import annotations

import sys
import time
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the simulated demo (every scenario by default)")
    p.add_argument("--scenario", default="all", help="a scenario name (see `gesturebot scenarios`) or 'all'")
    p.add_argument("--seed", type=int, default=0, help="world and simulated-user seed")
    p.add_argument("--headless", action="store_true",
                   help="no live viewer (otherwise Rerun's web viewer is served on http://127.0.0.1:9090)")
    p.add_argument("--speed", type=float, default=0.0,
                   help="sim seconds per wall second (0 = as fast as possible)")
    p.add_argument("--record", default="out/demo", help="folder for one MCAP recording per scenario ('' = none)")
    p.add_argument("--video", default="out/demo/robot.mp4",
                   help="video of the robot (.mp4 or .gif) for --video-scenario ('' = none)")
    p.add_argument("--video-scenario", default="put_into_occupied_bowl",
                   help="which scenario the video shows (the chosen one when --scenario names one)")
    p.add_argument("--quiet", action="store_true", help="results table only")
    p.set_defaults(func=run)


def run(args) -> int:
    from pipelines.bench._report import table
    from pipelines.scenario_run import run_scenario
    from pipelines.scenarios import load_scenario, scenario_names

    names = scenario_names() if args.scenario == "all" else [load_scenario(args.scenario).name]
    filmed = names[0] if len(names) == 1 else args.video_scenario
    viewer = None if args.headless else live_viewer()
    if viewer is not None and args.speed <= 0:
        args.speed = 1.0  # someone is watching: real time
    rows, failed = [], []
    for name in names:
        print(f"\n=== {name}: {load_scenario(name).description}", flush=True)
        sink, recording = make_sink(args.record, name)
        sim = {}
        if args.video and name == filmed:
            sim = {"video": args.video, "video_camera": "front", "video_fps": 15}
        pace = Pacer(args.speed)
        out = run_scenario(name, seed=args.seed, echo=None if args.quiet else pace.echo,
                           sim_overrides=sim, sink=chain(sink, pace, viewer))
        if recording is not None:
            recording.close()
        for check, ok, detail in out.checks:
            print(f"  {'pass' if ok else 'FAIL'}  {check}: {detail}", flush=True)
        rows.append((name, "ok" if out.success else "FAILED", out.completion_s, out.user_s, out.wall_s,
                     ", ".join(out.intents) or "-"))
        if not out.success:
            failed.append(name)
    print()
    print(table(("scenario", "result", "task s", "user s", "wall s", "intents"), rows,
                title=f"{len(names) - len(failed)}/{len(names)} scenarios succeeded (seed {args.seed})"))
    if args.record:
        print(f"recordings: {args.record}/<scenario>.mcap (replay: gesturebot replay FILE; view: gesturebot view FILE)")
    if args.video and filmed in names:
        print(f"video of {filmed}: {args.video}")
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    if viewer is not None and sys.stdin.isatty():   # someone is watching: the view stays until they close it
        print("the live viewer stays open: Ctrl-C to close it", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 1 if failed else 0


def make_sink(folder: str, name: str):
    """An MCAP recorder fed by the closed loop (log time = sim time), or (None, None)."""
    if not folder:
        return None, None
    from pipelines.engines.compose import default_path
    from runtime.provenance import provenance
    from services.recorder.node import McapSink

    compose = default_path()
    sink = McapSink(Path(folder) / f"{name}.mcap", namespace="gb",
                    metadata={**provenance(), "scenario": name, "mode": "in-process closed loop",
                              "compose_file": str(compose), "compose": Path(compose).read_text(),
                              "profiles": "", "namespace": "gb"})
    return (lambda now, topic, payload: sink.put(f"gb/{topic}", payload, int(now * 1e9))), sink


def live_viewer():
    """Rerun's web viewer fed from the closed loop (services/viewer), or None if it cannot start."""
    from schemas.keys import TOPICS
    from runtime.codec import decode
    from services.viewer.node import Viewer
    from services.viewer.sink import RerunSink

    try:
        sink = RerunSink(web=True)
    except Exception as exc:  # a port in use, no rerun: the demo still runs
        print(f"(no live viewer: {exc})", file=sys.stderr)
        return None
    print(f"live viewer: {sink.url}", flush=True)
    viewer = Viewer(sink=sink)
    wanted = set(viewer.handlers)
    return lambda now, topic, payload: viewer.handle(topic, decode(payload, TOPICS[topic])) if topic in wanted else None


def chain(*sinks):
    live = [s for s in sinks if s is not None]
    return lambda now, topic, payload: [s(now, topic, payload) for s in live]


class Pacer:
    """Holds the run to ``speed`` sim seconds per wall second (0: no pacing)."""

    def __init__(self, speed: float) -> None:
        self.speed = speed
        self.start = None

    def __call__(self, now: float, topic: str, payload: bytes) -> None:
        if self.speed <= 0 or topic != "sim/state":
            return
        if self.start is None:
            self.start = (time.perf_counter(), now)
        ahead = (now - self.start[1]) / self.speed - (time.perf_counter() - self.start[0])
        if ahead > 0:
            time.sleep(ahead)

    @staticmethod
    def echo(line: str) -> None:
        print(line, flush=True)
