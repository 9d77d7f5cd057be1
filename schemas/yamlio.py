"""YAML read the one way every loader here reads it: safe, and with libyaml's C parser where
PyYAML has it (the pure-Python one costs some 0.1 s per scenario on the few files a run reads)."""
from __future__ import annotations

import yaml

SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def safe_load(text: str):
    return yaml.load(text, Loader=SAFE_LOADER)
