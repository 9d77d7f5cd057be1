"""How false activations trade against swipes found, from ``gesturebot train dynamic --cv`` reports
(out/swipe_cv.json): balanced accuracy against false activations at every firing threshold of the
sweep, on SHREC'17's segmented recordings (other motions; drawn X, V, +) and on the chains of
SHREC'17 and SFINGE3D, one line per report (e.g. two models).

``python -m pipelines.training.swipe_plot REPORT.json [REPORT.json ...] [--labels A,B] [--out PNG]``
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

PANELS = (("SHREC'17 segmented: other motions", "thresholds", "SHREC17", "false_activation_rate_other"),
          ("SHREC'17 segmented: drawn X, V, +", "thresholds", "SHREC17", "false_activation_rate_drawn"),
          ("SHREC'17 chains (no rest between)", "chain_thresholds", "SHREC17", "false_activation_rate"),
          ("SFINGE3D 1-18 chains", "chain_thresholds", "SFINGE3D", "false_activation_rate"))
SHIPPED = "0.7 / 0.9"


def curves(report: dict, path: str = "report") -> list[list[tuple[str, float, float]]]:
    """Per panel: (threshold pair, false activations, balanced accuracy) at every threshold."""
    out = []
    for _, block, source, fa in PANELS:
        if block not in report:
            raise ValueError(f"{path}: no '{block}' (written by 'gesturebot train dynamic --cv')")
        out.append([(pair, r[source][fa], r[source]["balanced_accuracy"]) for pair, r in report[block].items()
                    if source in r])
    return out


def plot(reports: list[dict], labels: list[str], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PANELS), figsize=(4.2 * len(PANELS), 4), sharey=True)
    for report, label in zip(reports, labels):
        for ax, points in zip(axes, curves(report)):
            line, = ax.plot([p[1] for p in points], [p[2] for p in points], "o-", label=label, ms=4)
            for pair, x, y in points:
                if pair == SHIPPED:
                    ax.plot([x], [y], "*", ms=14, color=line.get_color())
    for ax, (title, *_rest) in zip(axes, PANELS):
        ax.set(title=title, xlabel="false activations")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("balanced accuracy (swipes found)")
    axes[0].legend(title=f"star: {SHIPPED}", loc="lower right")
    fig.suptitle("Swipes cross-validated by subject: every palm / tip firing threshold of the sweep")
    return save(fig, out)


def save(fig, out: Path) -> Path:
    """The figure laid out and written to ``out`` (its folder made), then closed."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reports", nargs="+")
    ap.add_argument("--labels", help="comma-separated, one per report (default: the file names)")
    ap.add_argument("--out", default="out/swipe_tradeoff.png")
    args = ap.parse_args(argv)
    labels = args.labels.split(",") if args.labels else [Path(p).stem for p in args.reports]
    if len(labels) != len(args.reports):
        raise SystemExit(f"swipe_plot: {len(labels)} labels for {len(args.reports)} reports")
    reports = []
    for path in args.reports:
        report = json.loads(Path(path).read_text())
        curves(report, path)                          # refused before anything is drawn
        reports.append(report)
    print(f"wrote {plot(reports, labels, Path(args.out))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
