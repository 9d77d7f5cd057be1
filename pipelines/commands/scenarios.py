"""``gesturebot scenarios [--run NAME|all] [--seed N] [--json]``: list the task scenarios, or run
them end to end in the in-process closed loop and print a results table."""
from __future__ import annotations

import json
import sys


def register(sub) -> None:
    p = sub.add_parser("scenarios", help="list the task scenarios, or run them (--run)")
    p.add_argument("--run", metavar="NAME", help="a scenario name, or 'all'")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON object per line of results")
    p.add_argument("--quiet", action="store_true", help="no live trace")
    p.add_argument("--live", action="store_true",
                   help="over live Zenoh, every service in its own process (default: in-process lock-step)")
    p.add_argument("--speed", type=float, default=2.0, help="with --live: sim seconds per wall second")
    p.set_defaults(func=run)


def run(args) -> int:
    from pipelines.bench._report import table
    from pipelines.scenarios import load_scenario, scenario_names

    names = scenario_names()
    if not args.run:
        rows = []
        for n in names:
            s = load_scenario(n)
            rows.append((n, s.complexity, "yes" if s.study else "", s.scene, s.operator))
        print(table(("scenario", "S_c", "study", "scene", "operator script"), rows))
        return 0
    from pipelines.scenario_run import run_scenario

    chosen = names if args.run == "all" else [args.run]
    failures = 0
    rows = []
    for name in chosen:
        echo = None if args.quiet else (lambda line: print(line, flush=True))
        if echo:
            print(f"== {name}")
        if args.live:
            from pipelines.live_scenario import run_live

            out = run_live(name, seed=args.seed, speed=args.speed, log=sys.stdout if echo else None)
        else:
            out = run_scenario(name, seed=args.seed, echo=echo)
        failures += not out.success
        rows.append((name, "ok" if out.success else "FAILED", out.completion_s, out.user_s, out.wall_s,
                     "; ".join(d for _, ok, d in out.checks if not ok) or out.reason))
        if args.json:
            import msgspec

            print(json.dumps(msgspec.to_builtins(out)))
    print(table(("scenario", "result", "completion s", "user s", "wall s", "why not"), rows), file=sys.stderr if args.json else sys.stdout)
    return 1 if failures else 0
