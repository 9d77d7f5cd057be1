"""The trade-off plot of `train dynamic --cv` reports."""
import pytest

from pipelines.training.swipe_plot import PANELS, curves, main


def _report(shift=0.0):
    seg = {"SHREC17": {"balanced_accuracy": 0.8 + shift, "false_activation_rate_other": 0.05,
                       "false_activation_rate_drawn": 0.1}}
    chain = {s: {"balanced_accuracy": 0.6 + shift, "false_activation_rate": 0.2} for s in ("SHREC17", "SFINGE3D")}
    return {"thresholds": {"0.5 / 0.9": seg, "0.7 / 0.9": seg},
            "chain_thresholds": {"0.5 / 0.9": chain, "0.7 / 0.9": chain}}


def test_each_panel_reads_its_source_and_rate_at_every_threshold():
    panels = curves(_report())
    assert len(panels) == len(PANELS) and all(len(p) == 2 for p in panels)
    assert panels[1][0] == ("0.5 / 0.9", 0.1, 0.8)          # drawn shapes
    assert panels[3][1] == ("0.7 / 0.9", 0.2, 0.6)          # SFINGE3D chains


def test_plot_of_two_reports_and_a_report_without_the_sweep_refused(tmp_path):
    import json
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_report()))
    b.write_text(json.dumps(_report(0.1)))
    assert main([str(a), str(b), "--out", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 10_000
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"by_source": {}}))
    with pytest.raises(ValueError, match="bad.json: no 'thresholds'"):
        main([str(a), str(bad), "--out", str(tmp_path / "q.png")])
    assert not (tmp_path / "q.png").exists()
