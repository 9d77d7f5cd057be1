"""``gesturebot calibrate camera|swipes|static``.

``calibrate camera``: place the camera in the world. Touch each of a few known world
points with the index fingertip and hold it still; the camera source measures them and a rigid fit
gives the camera's pose, printed as hand_source settings (and written to ``--out``).

``calibrate swipes --demos DEMOS.npz --sensor SOURCE [--out PROFILE.json]``: a personal
swipe profile from one person's demonstrations (a trajectories file: palm, offsets, labels, fps,
optionally tip; k of each swipe plus a few other motions): the shipped swipe model with the
person's strokes as templates (pipelines/training/dynamic.py personalise). ``SOURCE`` is the
HandFrame source the demonstrations came from (leap, camera, ...): the swipe_detector applies the
profile (``--set profile=FILE``) to frames of that source only.

``calibrate swipes --live SOURCE [--source-set KEY=VALUE ...] [--k 2] [--others 3]``: the same
from the live hand source (hand_source with ``source=SOURCE``): the terminal prompts for each take
(pipelines/training/demonstrations.py); the profile's sensor is the frames' own source, and
``--save-demos FILE.npz`` keeps the takes as a trajectories file. Live, every prompt and the outcome
(the profile written, or why not) also go on the bus as ``calibration/prompt``
(schemas/calibration.py), which the viewer draws: the command is a bus client of
$GB_BUS_CONFIG / $GB_NAMESPACE, as ``gesturebot stop`` is (the secure profile's ``operator``).

``calibrate static --demos DEMOS.npz --sensor SOURCE [--out PROFILE.json] [--model M]``, or
``calibrate static --live SOURCE [--k 2] [--others 3]`` (prompted takes, the held second half of
each; pipelines/training/static_demonstrations.py): a
personal static profile (services/static_classifier/profile.py) from one person's held hand
shapes: X (frames x features, native 74 or leap57 57, told apart by width), y (0..7 the static
gestures in catalogue order, 8 none for other hand shapes), k demonstrations of each. The
static_classifier applies it (``--set profile=FILE``) to frames of that source only; its model must
read the same layout (native by default).
"""
from __future__ import annotations

import sys
import time


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="calibrate: `calibrate camera` places the webcam in the world, "
                                             "`calibrate swipes|static` makes a personal swipe or static-gesture profile "
                                             "from demonstrations")
    p.add_argument("what", choices=["camera", "swipes", "static"])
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
    p.add_argument("--demos", help="swipes: one person's demonstrations (trajectories .npz); static: their held "
                                   "hand shapes (X, y .npz)")
    p.add_argument("--sensor", help="swipes, static: the HandFrame source they were recorded with (e.g. leap)")
    p.add_argument("--model", help="static: the model the profile is for (default: the shipped one of the demos' layout)")
    p.add_argument("--swipe-model", help="swipes: the model to calibrate (default data/models/swipe_detector.json)")
    p.add_argument("--live", metavar="SOURCE", help="swipes, static: take the demonstrations from this hand source (leap, camera, "
                                                    "operator = the simulated person, ...) with prompts")
    p.add_argument("--source-set", action="append", default=[], metavar="KEY=VALUE",
                   help="--live: a hand_source setting (e.g. script=..., device=0)")
    p.add_argument("--k", type=int, default=2, help="--live: takes of each swipe or static gesture")
    p.add_argument("--others", type=int, default=3, help="--live: takes of 'anything else'")
    p.add_argument("--take-s", type=float, default=3.0, help="--live: seconds per take")
    p.add_argument("--save-demos", help="--live: also write the takes to this file (swipes: trajectories .npz; static: X, y .npz)")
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


class Prompter:
    """A calibration's prompts and its outcome: printed (a failure on stderr) and, given a bus
    (live), published on calibration/prompt for the viewer. The outcome is stamped by the clock the
    hand source is ticked with (take_live: wall clock), so in the frames' time."""

    TOPIC = "calibration/prompt"

    def __init__(self, calibrating: str, bus=None) -> None:
        self.calibrating, self.bus = calibrating, bus
        self.last = None                      # the last prompt published

    def show(self, prompt) -> None:
        """One of the takes' prompts (demonstrations.DemoTakes.feed)."""
        print(prompt.text, flush=True)
        self._publish(prompt)

    def done(self, text: str, profile: str) -> int:
        print(text, flush=True)
        self._publish(self._outcome("done", text, profile))
        return 0

    def fail(self, reason: str, code: int) -> int:
        print(f"gesturebot calibrate {self.calibrating}: {reason}", file=sys.stderr, flush=True)
        self._publish(self._outcome("failed", reason))
        return code

    def _outcome(self, phase: str, text: str, profile: str = ""):
        from schemas import CalibrationPrompt

        last = self.last
        return CalibrationPrompt(stamp=time.time(), calibrating=self.calibrating,
                                 phase=phase, text=text, take=last.take if last else 0,
                                 takes=last.takes if last else 0, profile=profile)

    def _publish(self, prompt) -> None:
        self.last = prompt
        if self.bus is not None:
            from runtime.codec import encode

            self.bus.put(self.TOPIC, encode(prompt))


def run(args) -> int:
    if args.what in ("swipes", "static"):
        calibrate = run_swipes if args.what == "swipes" else run_static
        if not args.live:
            return calibrate(args, Prompter(args.what))
        from runtime.bus import Bus
        from runtime.config import load_bus_config

        with Bus(load_bus_config()) as bus:
            # a viewer already open hears the first prompt; without one this is the only wait
            bus.wait_matched([Prompter.TOPIC], timeout=2.0)
            return calibrate(args, Prompter(args.what, bus))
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


def run_swipes(args, prompter: Prompter) -> int:
    from pathlib import Path

    from pipelines.training.dynamic import Recording, personalise
    from schemas.gesture import DYNAMIC_GESTURES
    from services.swipe_detector.model import default_model_path, load_model, save_model

    if args.live:
        got = checked_live(args, prompter, lambda: live_demos(args, prompter))
        if got is None:
            return 2
        (demos,), sensor = got
    elif args.demos and args.sensor:
        from pipelines.evaluation.datasets import read_trajectories

        trajs, labels, fps = read_trajectories(args.demos)
        demos = [Recording(p, fps, lab, "calibration", "user", trial=i) for i, (p, lab) in enumerate(zip(trajs, labels))]
        sensor = args.sensor
    else:
        return prompter.fail("--demos DEMOS.npz and --sensor SOURCE, or --live SOURCE, are required", 2)
    shown = sorted({d.label for d in demos if d.label in DYNAMIC_GESTURES})
    if not shown:
        return prompter.fail(f"no swipe demonstration (labels {sorted({d.label for d in demos})})", 2)
    try:
        model = personalise(load_model(args.swipe_model or default_model_path()), demos)
    except ValueError as exc:
        return prompter.fail(str(exc), 1)
    model.sensor = sensor
    out = Path(args.out or "out/swipe_profile.json")
    save_model(model, out)
    return prompter.done(f"wrote {out}: {len(demos)} demonstrations ({', '.join(shown)} and "
                         f"{sum(d.label not in DYNAMIC_GESTURES for d in demos)} other motions), sensor {sensor!r}; "
                         f"use it with: gesturebot service swipe_detector --set profile={out}", str(out))


def checked_live(args, prompter: Prompter, collect):
    """``collect()`` -> (*takes, the frames' source) from the live hand source, as (takes, source);
    None, after saying why, when the takes failed or came from another source than ``--sensor``."""
    try:
        *takes, sensor = collect()
    except ValueError as exc:
        prompter.fail(str(exc), 2)
        return None
    if args.sensor and args.sensor != sensor:
        prompter.fail(f"the frames came from {sensor!r}, not --sensor {args.sensor!r}", 2)
        return None
    return takes, sensor


def live_demos(args, prompter: Prompter):
    """(Recordings of the prompted takes, the frames' source) from the live hand source."""
    from pipelines.evaluation.datasets import write_trajectories
    from pipelines.training.demonstrations import DemoTakes, prompts

    takes = take_live(args, DemoTakes(prompts(args.k, args.others), take_s=args.take_s),
                      "make each motion once when prompted, then hold the hand still", prompter)
    demos = takes.recordings()
    if args.save_demos:
        write_trajectories(args.save_demos, [d.pos for d in demos], [d.label for d in demos], demos[0].fps)
        print(f"takes written to {args.save_demos}")
    return demos, takes.source


def take_live(args, takes, how: str, prompter: Prompter):
    """``takes`` (demonstrations.DemoTakes) filled from the live hand source ``args.live``, the
    prompter showing each prompt (terminal and bus)."""
    import yaml

    from pipelines.engines.catalog import make_node

    settings = {"source": args.live}
    for pair in args.source_set:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--source-set {pair!r}: expected KEY=VALUE")
        settings[key] = yaml.safe_load(value)
    source = make_node("hand_source", settings)
    print(f"{len(takes.labels)} takes of {args.take_s:.0f} s: {how}", flush=True)
    deadline = time.monotonic() + len(takes.labels) * (args.take_s + 1.0) * 3 + 10.0
    try:
        while not takes.done and time.monotonic() < deadline and source.exit_code is None:
            for topic, frame in source.tick(time.time()):
                if topic == "hand/frame":
                    prompt = takes.feed(frame)
                    if prompt:
                        prompter.show(prompt)
            time.sleep(0.005)
    finally:
        source.close()
    if not takes.done:
        raise ValueError(f"the hand source stopped after {len(takes.takes)} of {len(takes.labels)} takes")
    return takes


def run_static(args, prompter: Prompter) -> int:
    import numpy as np

    from services.static_classifier.model import StaticModel, default_model_path
    from services.static_classifier.profile import N_FEATURES, PersonalTerm, ProfileError, fit_profile, save_profile

    if args.live:
        model_path = args.model or default_model_path("native")
        model = StaticModel.load(model_path)
        got = checked_live(args, prompter, lambda: live_static_demos(args, model, prompter))
        if got is None:
            return 2
        (X, y), sensor = got
    elif args.demos and args.sensor:
        try:
            with np.load(args.demos, allow_pickle=False) as z:
                X, y = np.asarray(z["X"], float), np.asarray(z["y"]).astype(int)
        except (OSError, KeyError, ValueError) as exc:
            return prompter.fail(f"{args.demos}: cannot read X and y ({exc})", 2)
        layout = next((name for name, n in N_FEATURES.items() if X.ndim == 2 and X.shape[1] == n), None)
        if layout is None:
            return prompter.fail(f"{args.demos}: X {X.shape} is neither layout "
                                 f"({', '.join(f'{k} {n}' for k, n in N_FEATURES.items())} features per frame)", 2)
        model_path = args.model or default_model_path(layout)
        model, sensor = StaticModel.load(model_path), args.sensor
    else:
        return prompter.fail("--demos DEMOS.npz and --sensor SOURCE, or --live SOURCE, are required", 2)
    try:
        profile = fit_profile(X, y, model.classes, model.layout, sensor,
                              meta={"demos": str(args.demos or f"live {args.live}"), "model": str(model_path)})
        PersonalTerm(profile, model)
    except ProfileError as exc:
        return prompter.fail(str(exc), 2)
    out = save_profile(profile, args.out or "out/static_profile.json")
    shown = ", ".join(f"{model.classes[c]} {int(np.sum(y == c))}" for c in np.unique(y))
    return prompter.done(f"wrote {out}: {len(profile.prototypes)} of {len(X)} frames kept ({shown}), layout "
                         f"{model.layout}, sensor {sensor!r}; use it with: gesturebot service static_classifier "
                         f"--set profile={out}"
                         + ("" if args.model is None and model.layout == "native" else f" --set model={model_path}"),
                         str(out))


def live_static_demos(args, model, prompter: Prompter):
    """(X, y, the frames' source) of the prompted held hand shapes from the live hand source;
    ``--save-demos`` keeps them as an X, y .npz (the ``--demos`` format)."""
    import numpy as np

    from pipelines.training.static_demonstrations import StaticTakes, static_prompts

    takes = take_live(args, StaticTakes(static_prompts(args.k, args.others), take_s=args.take_s),
                      "show each hand shape when prompted and hold it still", prompter)
    X, y = takes.frames(model)
    if args.save_demos:
        np.savez_compressed(args.save_demos, X=X.astype(np.float32), y=y)
        print(f"takes written to {args.save_demos}")
    return X, y, takes.source
