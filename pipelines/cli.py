"""``gesturebot``: one entry point; each subcommand lives in pipelines/commands/<name>.py and
exposes ``register(subparsers)`` which sets ``func(args) -> int`` on its parser."""
from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS = [
    "service", "schema", "up", "ps", "record", "replay", "echo", "export",
    "train", "eval", "bench", "scenarios", "demo", "view", "stop", "certs", "calibrate",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gesturebot", description="Command a robot arm with gesture sentences.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"pipelines.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        from schemas.domain import domain
        domain()  # the domain catalogue, read and checked before any command
    except ValueError as exc:  # schemas.domain.DomainError: the catalogue's bad entry, named
        print(f"gesturebot: {exc}", file=sys.stderr)
        return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from runtime.config import ConfigError

    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:  # a bad file or setting: refused before anything starts
        print(f"gesturebot {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
