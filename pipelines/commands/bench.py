"""``gesturebot bench NAME [options]``: run a benchmark or experiment pipeline from
pipelines/bench/<NAME>.py (each has ``main(argv) -> int``; ``--json`` prints one JSON object last)."""
from __future__ import annotations

import argparse
import importlib
import pkgutil

import pipelines.bench as bench_pkg


def bench_names() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(bench_pkg.__path__) if not m.name.startswith("_"))


def register(sub) -> None:
    p = sub.add_parser("bench", help=f"benchmarks and experiments: {', '.join(bench_names())}", add_help=False)
    p.add_argument("name")
    p.add_argument("rest", nargs=argparse.REMAINDER)
    p.set_defaults(func=run)


def run(args) -> int:
    names = bench_names()
    if args.name == "all":
        return max((importlib.import_module(f"pipelines.bench.{n}").main(args.rest) for n in names), default=0)
    if args.name not in names:
        print(f"gesturebot bench: no benchmark {args.name!r}; known: {', '.join(names)}, all")
        return 2
    return importlib.import_module(f"pipelines.bench.{args.name}").main(args.rest)
