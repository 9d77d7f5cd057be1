"""Shared output of benchmark pipelines: a readable table, then (with --json) one JSON line."""
from __future__ import annotations

import json
import sys
from typing import Sequence


def table(headers: Sequence[str], rows: Sequence[Sequence], title: str = "") -> str:
    cells = [[str(h) for h in headers]] + [[fmt(c) for c in row] for row in rows]
    numeric = [[False] * len(headers)] + [[isinstance(c, (int, float)) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = [title] if title else []
    for n, (row, nums) in enumerate(zip(cells, numeric)):
        lines.append("  ".join(c.rjust(w) if num else c.ljust(w) for c, w, num in zip(row, widths, nums)).rstrip())
        if n == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def emit(result: dict, as_json: bool, text: str = "") -> None:
    """Print the human table (to stderr when --json, so stdout's last line is the JSON)."""
    if text:
        print(text, file=sys.stderr if as_json else sys.stdout, flush=True)
    if as_json:
        print(json.dumps(result, sort_keys=True), flush=True)


def percentiles(values: Sequence[float], digits: int = 2) -> dict:
    """p50, p99 and max of ``values`` (None each when there are none)."""
    if not values:
        return {"p50": None, "p99": None, "max": None}
    import numpy as np

    a = np.asarray(values, float)
    return {"p50": round(float(np.percentile(a, 50)), digits), "p99": round(float(np.percentile(a, 99)), digits),
            "max": round(float(a.max()), digits)}
