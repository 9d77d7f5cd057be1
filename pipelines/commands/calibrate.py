"""``gesturebot calibrate swipes --demos DEMOS.npz --sensor SOURCE [--out PROFILE.json]``: a personal
swipe profile from one person's demonstrations (a trajectories file: palm, offsets, labels, fps;
k of each swipe plus a few other motions), the shipped swipe model fine-tuned on them
(pipelines/training/dynamic.py personalise). ``SOURCE`` is the HandFrame source the
demonstrations came from (leap, sim, ...): the dtw_classifier applies the profile
(``--set profile=FILE``) to frames of that source only."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="calibrate: `calibrate swipes` makes a personal swipe profile from demonstrations")
    p.add_argument("what", choices=["swipes"])
    p.add_argument("--demos", help="one person's demonstrations (trajectories .npz)")
    p.add_argument("--sensor", help="the HandFrame source they were recorded with (e.g. leap)")
    p.add_argument("--swipe-model", help="the model to calibrate (default data/models/swipe_detector.json)")
    p.add_argument("--out", default="out/swipe_profile.json")
    p.set_defaults(func=run)


def run(args) -> int:
    if not (args.demos and args.sensor):
        print("gesturebot calibrate swipes: --demos DEMOS.npz and --sensor SOURCE are required")
        return 2
    from pipelines.evaluation.datasets import read_trajectories
    from pipelines.training.dynamic import Recording, personalise
    from schemas.gesture import DYNAMIC_GESTURES
    from services.dtw_classifier.model import default_model_path, load_model, save_model

    trajs, labels, fps = read_trajectories(args.demos)
    shown = sorted({lab for lab in labels if lab in DYNAMIC_GESTURES})
    if not shown:
        print(f"gesturebot calibrate swipes: {args.demos} holds no swipe demonstration (labels {sorted(set(labels))})")
        return 2
    model = personalise(load_model(args.swipe_model or default_model_path()),
                        [Recording(p, fps, lab, "calibration", "user", trial=i) for i, (p, lab) in enumerate(zip(trajs, labels))])
    model.sensor = args.sensor
    save_model(model, args.out)
    print(f"wrote {args.out}: {len(trajs)} demonstrations ({', '.join(shown)} and {sum(l not in DYNAMIC_GESTURES for l in labels)} "
          f"other motions), sensor {args.sensor!r}; use it with: gesturebot service dtw_classifier --set profile={Path(args.out)}")
    return 0
