"""``gesturebot calibrate camera|swipes``.

``calibrate camera``: place the camera in the world. Touch each of a few known world
points with the index fingertip and hold it still; the camera source measures them and a rigid fit
gives the camera's pose, printed as hand_source settings (and written to ``--out``).

``calibrate swipes --demos DEMOS.npz --sensor SOURCE [--out PROFILE.json]``: a personal
swipe profile from one person's demonstrations (a trajectories file: palm, offsets, labels, fps;
k of each swipe plus a few other motions), the shipped swipe model fine-tuned on them
(pipelines/training/dynamic.py personalise). ``SOURCE`` is the HandFrame source the
demonstrations came from (leap, sim, ...): the dtw_classifier applies the profile
(``--set profile=FILE``) to frames of that source only.
"""
from __future__ import annotations

import sys
import time


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="calibrate: `calibrate camera` places the webcam in the world, "
                                             "`calibrate swipes` makes a personal swipe profile from demonstrations")
    p.add_argument("what", choices=["camera", "swipes"])
    p.add_argument("--device", type=int, default=None, help="webcam index (default 0)")
    p.add_argument("--path", help="a video file or stream URL instead of a webcam")
    p.add_argument("--points",
                   help="world points to touch, m: 'x,y,z x,y,z x,y,z ...' (>= 3, not on one line)")
    p.add_argument("--hold", type=float, default=1.0, help="seconds the fingertip must stay still on a point")
    p.add_argument("--hfov-deg", type=float, default=60.0, help="the camera's horizontal field of view")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for each touch")
    p.add_argument("--max-rms", type=float, default=0.03, help="refuse a fit whose residual is larger (m)")
    p.add_argument("--out", help="camera: write the settings to this YAML file (gesturebot service hand_source "
                                 "--config); swipes: the profile (default out/swipe_profile.json)")
    p.add_argument("--demos", help="swipes: one person's demonstrations (trajectories .npz)")
    p.add_argument("--sensor", help="swipes: the HandFrame source they were recorded with (e.g. leap)")
    p.add_argument("--swipe-model", help="swipes: the model to calibrate (default data/models/swipe_detector.json)")
    p.set_defaults(func=run)


def parse_points(text: str):
    import numpy as np

    try:
        pts = np.array([[float(c) for c in p.split(",")] for p in text.split()])
    except ValueError:
        pts = np.empty((0, 0))
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
        raise SystemExit(f"calibrate camera: --points {text!r}: expected at least three 'x,y,z' points")
    return pts


def run(args) -> int:
    if args.what == "swipes":
        return run_swipes(args)
    if not args.points:
        print("gesturebot calibrate camera: --points is required")
        return 2
    import numpy as np
    import yaml

    from pipelines.engines.catalog import make_node
    from services.hand_source.camera_calibration import StillPoint, pose_settings, rigid_fit

    world = parse_points(args.points)
    config = {"source": "camera", "hfov_deg": args.hfov_deg, "image_hz": 0,
              **({"path": args.path} if args.path else {"device": args.device or 0})}
    try:
        source = make_node("hand_source", config)
    except ValueError as exc:
        print(f"calibrate camera: {exc}", file=sys.stderr)
        return 2
    touched = []
    try:
        for k, target in enumerate(world):
            print(f"[{k + 1}/{len(world)}] touch ({', '.join(f'{x:.3f}' for x in target)}) with your index "
                  f"fingertip and hold it still for {args.hold:.1f} s", flush=True)
            still, deadline, found = StillPoint(args.hold), time.monotonic() + args.timeout, None
            while found is None and time.monotonic() < deadline and source.exit_code is None:
                for topic, frame in source.tick(time.time()):
                    if topic == "hand/frame" and frame.hands and found is None:
                        found = still.add(frame.stamp, frame.hands[0].fingers[1].bones[3].next_joint)
                time.sleep(0.005)
            if found is None:
                print(f"calibrate camera: no still fingertip on point {k + 1} within {args.timeout:.0f} s",
                      file=sys.stderr)
                return 1
            touched.append(found)
            print(f"    measured at ({', '.join(f'{x:.3f}' for x in found)}) in the camera frame", flush=True)
    finally:
        source.close()
    try:
        R, t, rms = rigid_fit(np.array(touched), world)
    except ValueError as exc:
        print(f"calibrate camera: {exc}", file=sys.stderr)
        return 1
    settings = pose_settings(R, t)
    print(f"camera pose: rms {rms * 100:.1f} cm over {len(world)} points")
    if rms > args.max_rms:
        print(f"calibrate camera: the touches do not fit one camera placement (rms {rms * 100:.1f} cm > "
              f"{args.max_rms * 100:.0f} cm): touch the points again, farther apart", file=sys.stderr)
        return 1
    print("gesturebot up --profile camera " + " ".join(f"--set {k}=[{','.join(map(str, v))}]"
                                                       for k, v in settings.items()))
    if args.out:
        with open(args.out, "w") as f:
            yaml.safe_dump({"source": "camera", "hfov_deg": args.hfov_deg, **settings}, f, sort_keys=False)
        print(f"written to {args.out}")
    return 0


def run_swipes(args) -> int:
    from pathlib import Path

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
    out = args.out or "out/swipe_profile.json"
    save_model(model, out)
    print(f"wrote {out}: {len(trajs)} demonstrations ({', '.join(shown)} and {sum(l not in DYNAMIC_GESTURES for l in labels)} "
          f"other motions), sensor {args.sensor!r}; use it with: gesturebot service dtw_classifier --set profile={Path(out)}")
    return 0
