"""``gesturebot view SESSION.mcap [--save OUT.rrd] [--web] [--port N] [--screenshot PNG]``, or
``gesturebot view --live`` (the running dataflow, until Ctrl-C).

Reads a recording (pipelines/recording.py: log-time order, a truncated file up to its last closed
chunk), turns every message the viewer draws into Rerun data through the viewer service's own
node (so a recording looks exactly as the live view did), and writes an .rrd (open it with
``rerun OUT.rrd``) and/or serves Rerun's offline web viewer until Ctrl-C. Without ``--save`` the
web viewer is served. ``--screenshot`` opens the served viewer in headless Chromium, saves a PNG
and exits (docs, CI).
"""
from __future__ import annotations

import sys
import time


def register(sub) -> None:
    p = sub.add_parser("view", help="show a recording in Rerun: an .rrd file and/or the web viewer")
    p.add_argument("input", nargs="?", help="MCAP recording (none with --live)")
    p.add_argument("--live", action="store_true", help="draw the live bus instead, until Ctrl-C")
    p.add_argument("--save", metavar="OUT.rrd", help="write the Rerun recording to this file")
    p.add_argument("--web", action="store_true", help="serve the web viewer (default when --save is not given)")
    p.add_argument("--port", type=int, default=9090, help="web viewer port (default 9090)")
    p.add_argument("--grpc-port", type=int, default=9876, help="port of the data server the page reads (9876)")
    p.add_argument("--bind", default="127.0.0.1", help="address the web and data servers listen on (loopback by default)")
    p.add_argument("--hand-hz", type=float, default=30.0, help="draw hand frames at most this often (stamp time)")
    p.add_argument("--screenshot", metavar="PNG", help="with the web viewer: save a headless-Chromium screenshot, exit")
    p.add_argument("--wait", type=float, default=60.0, help="seconds --screenshot waits for the viewer to draw")
    p.set_defaults(func=run)


def convert(path, sink, config=None) -> dict:
    """Feed a recording through the viewer node into ``sink``; counts per topic."""

    from pipelines.recording import Recording
    from runtime.codec import decode
    from schemas.keys import TOPICS
    from services.viewer.node import Viewer

    viewer = Viewer(config, sink=sink)
    rec = Recording(path)
    drawn: dict[str, int] = {}
    skipped = 0
    for m in rec:
        if m.topic not in viewer.handlers:
            skipped += 1
            continue
        try:
            msg = decode(m.payload, TOPICS[m.topic])
        except Exception:  # a poisoned message (any decoder failure) is skipped, counted
            skipped += 1
            continue
        viewer.handle(m.topic, msg)
        drawn[m.topic] = drawn.get(m.topic, 0) + 1
    return {"drawn": drawn, "skipped": skipped, "truncated": rec.truncated, "error": rec.error}


def run(args) -> int:
    from pathlib import Path

    from services.viewer.node import ViewerConfig

    if args.live:
        return live(args)
    if not args.input:
        print("gesturebot view: give a recording (FILE.mcap) or --live", file=sys.stderr)
        return 2
    from pipelines.recording import check_file

    check_file(args.input)
    web = args.web or not args.save or bool(args.screenshot)
    try:
        config = ViewerConfig(hand_hz=args.hand_hz)
        from services.viewer.sink import RerunSink

        sink = RerunSink(save=args.save, web=web, web_port=args.port, grpc_port=args.grpc_port, bind=args.bind,
                         recording_id=Path(args.input).stem)
    except (ValueError, OSError) as exc:
        print(f"gesturebot view: {exc}", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    stats = convert(args.input, sink, config)
    sink.flush()
    total = sum(stats["drawn"].values())
    if not total and not stats["skipped"]:
        print(f"gesturebot view: {args.input}: no message in it"
              + (f" (truncated, {stats['error']})" if stats["truncated"] else ""), file=sys.stderr)
        sink.close()
        return 2
    print(f"drew {total} messages ({', '.join(f'{t} {n}' for t, n in sorted(stats['drawn'].items()))}) "
          f"as {sink.logged} records in {time.monotonic() - t0:.1f} s"
          + (f"; recording truncated ({stats['error']})" if stats["truncated"] else ""), file=sys.stderr)
    if args.save:
        print(f"wrote {args.save} (open it with: rerun {args.save})", file=sys.stderr)
    rc = 0
    try:
        if args.screenshot:
            rc = screenshot(sink.url, args.screenshot, args.wait)
        elif web:
            print(f"web viewer: {sink.url}  (Ctrl-C to stop)", file=sys.stderr)
            while True:
                time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        sink.close()
    return rc


def live(args) -> int:
    """The viewer service in the foreground, on the bus of $GB_BUS_CONFIG / $GB_NAMESPACE, until Ctrl-C."""
    from runtime.config import load_bus_config
    from runtime.service import setup_logging
    from services.viewer.node import Viewer, ViewerConfig

    setup_logging()
    if args.input or args.save or args.screenshot:
        print("gesturebot view --live: takes no recording, --save or --screenshot", file=sys.stderr)
        return 2
    viewer = Viewer(ViewerConfig(hand_hz=args.hand_hz, web_port=args.port, grpc_port=args.grpc_port, bind=args.bind))
    print("gesturebot view --live: Ctrl-C to close", file=sys.stderr)
    return viewer.serve(load_bus_config())


def screenshot(url: str, out: str, wait: float) -> int:
    from services.viewer.browser import Browser

    try:
        with Browser() as browser:
            shot = browser.screenshot(url, timeout=wait)
    except (FileNotFoundError, OSError, TimeoutError, EOFError, RuntimeError) as exc:
        print(f"gesturebot view --screenshot: {exc}", file=sys.stderr)
        return 2
    with open(out, "wb") as f:
        f.write(shot.png)
    foreign = [u for u in shot.requested if not u.startswith(("http://127.0.0.1", "http://localhost"))]
    print(f"screenshot {out}: {shot.colours} distinct colours after {shot.seconds:.1f} s; "
          f"{len(shot.requested)} requests, {len(foreign)} to other hosts" + (f": {foreign}" if foreign else ""),
          file=sys.stderr)
    return 0
