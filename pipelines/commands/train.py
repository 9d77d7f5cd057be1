"""``gesturebot train static|dynamic``: train the static-gesture models and the swipe detector.

  gesturebot train static                      both shipped models (native, leap57) from generated hands
  gesturebot train static --leap57 FILE.npz    a leap57 model on a toolbox-format file (X, y or
                                               X_train, y_train), optionally plus generated hands
  gesturebot train dynamic [--cv] [--data DIR]  the swipe detector (data/models/swipe_detector.json)
                                               from generated hands and the real sets learned from;
                                               --cv: first the leave-subjects-out report by subject
                                               and the personal calibration (out/swipe_cv.json)
"""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("train", help="train the static models / the swipe detector")
    p.add_argument("what", choices=["static", "dynamic"])
    p.add_argument("--layout", choices=["native", "leap57", "both"], default="both")
    p.add_argument("--leap57", metavar="FILE", help="toolbox-format .npz to train a leap57 model on")
    p.add_argument("--with-generated", action="store_true", help="with --leap57: add generated hands too")
    p.add_argument("--out", help="output file (default: data/models/static_<layout>.npz, data/models/swipe_detector.json)")
    p.add_argument("--n-per-class", type=int, default=6000, help="static: generated hands per class and network")
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--members", type=int, default=3, help="static: networks averaged, each on its own simulated users")
    p.add_argument("--cv", action="store_true", help="dynamic: cross-validate by subject first (out/swipe_cv.json)")
    p.add_argument("--cache", help="dynamic: candidates pickle to reuse between runs (written when absent)")
    p.add_argument("--augment", type=int, default=3, help="dynamic: augmented copies of each real recording")
    p.add_argument("--data", default=str(Path(__file__).resolve().parents[3] / "shared" / "data"),
                   help="dynamic: the real-hand data folder (absent: generated hands only)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def load_leap57(path: str, split: str = "train"):
    """(X, y) of a toolbox-format file: X/y, or X_train/y_train (split 'train') / X_test/y_test."""
    import numpy as np

    with np.load(path, allow_pickle=False) as z:
        if f"X_{split}" in z:
            return np.asarray(z[f"X_{split}"], float), np.asarray(z[f"y_{split}"]).astype(int)
        if "X" in z:
            return np.asarray(z["X"], float), np.asarray(z["y"]).astype(int)
        raise KeyError(f"{path}: expected arrays X, y or X_{split}, y_{split}; found {', '.join(z.files)}")


def run(args) -> int:
    from runtime.service import data_dir

    progress = not args.no_progress
    if args.what == "dynamic":
        from pipelines.training.swipe_report import train_dynamic

        return train_dynamic(args.data, args.out or data_dir() / "models" / "swipe_detector.json", args.seed,
                             args.augment, args.cv, progress, args.cache)
    from pipelines.training import static as T

    if args.leap57:
        import numpy as np

        from services.static_classifier import features as F
        from services.static_classifier.model import StaticModel

        X, y = load_leap57(args.leap57, "train")
        if args.with_generated:
            model = T.train_static("leap57", seed=args.seed, n_per_class=args.n_per_class, epochs=args.epochs,
                                   extra=(X, y), members=args.members, progress=progress)
        else:
            classes = T.CLASSES[: int(y.max()) + 1] if y.max() < len(T.CLASSES) else T.CLASSES
            layers, mean, std = T.fit_mlp(X, y, len(classes), epochs=args.epochs, seed=args.seed,
                                          prepare=F.INPUT_TRANSFORMS[F.INPUTS["leap57"]], progress=progress)
            model = StaticModel([layers], mean, std, classes, "leap57",
                                meta=dict(sources=[f"{args.leap57}: {len(y)} frames"]))
            model.temperature = T.fit_temperature(model, X, y)
            print(f"training accuracy {float(np.mean(model.predict(X) == y)):.4f}")
        out = Path(args.out or Path("out") / f"static_leap57_{Path(args.leap57).stem}.npz")
        T.save(model, out)
        print(f"wrote {out}")
        return 0
    layouts = ["native", "leap57"] if args.layout == "both" else [args.layout]
    for layout in layouts:
        model = T.train_static(layout, seed=args.seed, n_per_class=args.n_per_class, epochs=args.epochs,
                               members=args.members, progress=progress)
        out = Path(args.out) if args.out and len(layouts) == 1 else data_dir() / "models" / f"static_{layout}.npz"
        T.save(model, out)
        print(f"wrote {out} ({out.stat().st_size // 1024} KiB)")
    return 0
