"""Training the static-gesture model: generated hands (people/hand_model.py) and,
optionally, labelled real data (a toolbox leap57 file, or a dataset converted to one).

The MLP is trained with torch on one thread, then stored as numpy weights (StaticModel) with a
softmax temperature fitted on simulated users that took no part in training.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from schemas.gesture import NO_GESTURE, STATIC_GESTURES
from people import hand_model as hm
from services.static_classifier import features as F
from services.static_classifier.model import StaticModel

CLASSES = list(STATIC_GESTURES) + [NO_GESTURE]
MEMBER_SEED_STEP = 1000   # ensemble member k draws its users from seed + k * MEMBER_SEED_STEP


def generated_features(layout: str, seed: int, n_per_class: int, classes=CLASSES) -> tuple[np.ndarray, np.ndarray]:
    """Features and labels of ``n_per_class`` generated hands per class (users drawn from ``seed``)."""
    rng = np.random.default_rng(seed)
    hb, y = hm.generate_static(rng, n_per_class, classes=tuple(classes))
    X = F.compute(layout, hb.J, hb.palm, hb.wrist, hb.direction, hb.normal, hb.sign)
    return X, y


def fit_mlp(X: np.ndarray, y: np.ndarray, n_classes: int, hidden: int = 64, epochs: int = 30,
            lr: float = 3e-3, weight_decay: float = 1e-4, seed: int = 0, prepare=None,
            progress: bool = True, desc: str = "train static",
            standardise: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[list, np.ndarray, np.ndarray]:
    """Train a 2-hidden-layer ReLU MLP; returns (layers, mean, std). ``standardise`` (mean, std)
    is used as given (ensemble members share one), otherwise taken from the data."""
    import torch
    from tqdm import tqdm

    torch.set_num_threads(1)
    torch.manual_seed(seed)
    Xp = prepare(X) if prepare else X
    mean, std = standardise if standardise is not None else (Xp.mean(axis=0), Xp.std(axis=0) + 1e-6)
    Xt = torch.tensor((Xp - mean) / std, dtype=torch.float32)
    yt = torch.tensor(y, dtype=torch.long)
    net = torch.nn.Sequential(torch.nn.Linear(Xp.shape[1], hidden), torch.nn.ReLU(),
                              torch.nn.Linear(hidden, hidden), torch.nn.ReLU(),
                              torch.nn.Linear(hidden, n_classes))
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=epochs * ((len(Xt) + 255) // 256))
    loss_fn = torch.nn.CrossEntropyLoss(label_smoothing=0.02)
    gen = torch.Generator().manual_seed(seed)
    bar = tqdm(range(epochs), desc=desc, disable=not progress, leave=False)
    for _ in bar:
        perm = torch.randperm(len(Xt), generator=gen)
        total = 0.0
        for i in range(0, len(Xt), 256):
            idx = perm[i:i + 256]
            opt.zero_grad()
            loss = loss_fn(net(Xt[idx]), yt[idx])
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(idx)
        bar.set_postfix(loss=f"{total / len(Xt):.4f}")
    linear = [m for m in net if isinstance(m, torch.nn.Linear)]
    layers = [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy()) for m in linear]
    return layers, mean, std


def fit_temperature(model: StaticModel, X: np.ndarray, y: np.ndarray) -> float:
    """Temperature minimising the negative log-likelihood on held-out data (grid search)."""
    z = model.logits(X)
    best, best_t = np.inf, 1.0
    for t in np.exp(np.linspace(np.log(0.3), np.log(5.0), 60)):
        s = z / t
        s = s - s.max(axis=1, keepdims=True)
        nll = -(s[np.arange(len(y)), y] - np.log(np.exp(s).sum(axis=1))).mean()
        if nll < best:
            best, best_t = nll, t
    return float(best_t)


def train_static(layout: str = "native", seed: int = 0, n_per_class: int = 6000, epochs: int = 30,
                 hidden: int = 64, extra: tuple[np.ndarray, np.ndarray] | None = None,
                 classes: list[str] = CLASSES, members: int = 3, progress: bool = True, log=print) -> StaticModel:
    """Generate, train, calibrate: ``members`` networks, each on ``n_per_class`` hands per class
    of its own simulated users, logits averaged. ``extra`` adds labelled real features (same
    layout) to every member's training set."""
    t0 = time.time()
    prepare = F.INPUT_TRANSFORMS[F.INPUTS[layout]]
    source = [f"generated: {members} x {n_per_class} hands/class, users from seeds {seed}.."
              f"{seed + MEMBER_SEED_STEP * (members - 1)}"]
    if extra is not None:
        source.append(f"extra labelled frames: {len(extra[1])}")
    log(f"training {layout}: {members} networks ({'; '.join(source)})")
    ensemble, standardise = [], None
    for k in range(members):
        X, y = generated_features(layout, seed + MEMBER_SEED_STEP * k, n_per_class, classes)
        if extra is not None:
            X = np.concatenate([X, extra[0]])
            y = np.concatenate([y, extra[1]])
        layers, mean, std = fit_mlp(X, y, len(classes), hidden=hidden, epochs=epochs, seed=seed + k,
                                    prepare=prepare, progress=progress, standardise=standardise,
                                    desc=f"train static {layout} {k + 1}/{members}")
        standardise = (mean, std)
        ensemble.append(layers)
    model = StaticModel(ensemble, *standardise, classes, layout)
    Xv, yv = generated_features(layout, seed + 7919, max(300, n_per_class // 10), classes)
    model.temperature = fit_temperature(model, Xv, yv)
    acc = float((model.predict(Xv) == yv).mean())
    model.meta = dict(seed=seed, n_per_class=n_per_class, members=members, epochs=epochs, hidden=hidden,
                      sources=source, heldout_users_accuracy=acc, trained_s=round(time.time() - t0, 1))
    log(f"held-out simulated users: accuracy {acc:.4f}, temperature {model.temperature:.2f}")
    return model


def save(model: StaticModel, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    return path
