"""``gesturebot up [-f compose.yaml] [--profile P] [SERVICE...]``: start the dataflow, one process
per service, until Ctrl-C (see pipelines/engines/runner.py and docs/dataflow.md)."""
from __future__ import annotations

import os
import sys


def register(sub) -> None:
    p = sub.add_parser("up", help="start the services of a compose file (Ctrl-C stops them all)")
    p.add_argument("services", nargs="*", metavar="SERVICE", help="only these (and what they need)")
    p.add_argument("-f", "--file", help="compose file (default ./compose.yaml, else the project's)")
    p.add_argument("--profile", action="append", default=[],
                   help="enable a profile (repeatable; also $COMPOSE_PROFILES, comma-separated)")
    p.add_argument("--set", action="append", default=[], metavar="[SERVICE.]KEY=VALUE",
                   help="a setting for one service (without SERVICE: the one selected service that has KEY)")
    p.add_argument("--no-color", action="store_true", help="never colour the log prefixes")
    p.add_argument("--dry-run", action="store_true", help="validate and print the start order only")
    p.set_defaults(func=run)


def run(args) -> int:
    from pipelines.engines.compose import ComposeError, default_path, load
    from pipelines.engines.runner import Runner

    path = args.file or default_path()
    profiles = list(args.profile)
    profiles += [p for p in os.environ.get("COMPOSE_PROFILES", "").split(",") if p]
    try:
        compose = load(path)
        names = compose.select(args.services, profiles)
        compose.apply_sets(names, args.set)
    except ComposeError as exc:
        print(f"gesturebot up: {path}: {exc}", file=sys.stderr)
        return 2
    if not names:
        print(f"gesturebot up: {path}: no service selected (profiles: {', '.join(profiles) or 'none'})",
              file=sys.stderr)
        return 2
    if args.dry_run:
        for n in names:
            print(f"{n}: {' '.join(compose.services[n].command)}")
        return 0
    # the recorder stores the profiles with the compose text (what a replay needs to know)
    env = dict(os.environ, GB_PROFILES=",".join(profiles))
    runner = Runner(compose, names, color=False if args.no_color else None, env=env)
    return runner.run()
