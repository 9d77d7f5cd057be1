"""The static-gesture model at run time: a few small MLPs evaluated in numpy from saved weights.

Trained with torch (pipelines/training/static.py) and saved as one .npz: layer weights, the input
standardisation, the feature layout it reads and how it turns the layout into its input
(features.INPUTS), the class names (the static set plus ``none``) and
a softmax temperature fitted on held-out simulated users (temperature scaling), so the
probabilities are calibrated. The networks (members) learn from hands of different simulated users
and their logits are averaged: where real hands fall between what the generator makes, one
network's boundary is an accident of its seed, the average's much less so. Numpy inference of a 74-64-64-9 network costs a few microseconds,
well under the 1 ms budget, and needs no torch at run time.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import features as F


class StaticModel:
    def __init__(self, members: list[list[tuple[np.ndarray, np.ndarray]]], mean: np.ndarray, std: np.ndarray,
                 classes: list[str], layout: str, temperature: float = 1.0, meta: dict | None = None,
                 inputs: str | None = None):
        if not members:
            raise ValueError("a static model needs at least one network")
        self.members = [[(np.ascontiguousarray(W, dtype=np.float64), np.asarray(b, dtype=np.float64)) for W, b in layers]
                        for layers in members]
        self.mean = np.asarray(mean, dtype=np.float64)
        self.std = np.asarray(std, dtype=np.float64)
        self.classes = list(classes)
        self.layout = layout
        self.temperature = float(temperature)
        self.meta = meta or {}
        self.inputs = inputs or F.INPUTS[layout]
        if self.inputs not in F.INPUT_TRANSFORMS:
            raise ValueError(f"unknown model input transform {self.inputs!r} (known: {', '.join(F.INPUT_TRANSFORMS)})")

    # -- persistence
    def save(self, path: str | Path) -> None:
        arrays = {}
        for m, layers in enumerate(self.members):
            for i, (W, b) in enumerate(layers):
                arrays[f"W{m}_{i}"] = W.astype(np.float32)
                arrays[f"b{m}_{i}"] = b.astype(np.float32)
        header = dict(classes=self.classes, layout=self.layout, temperature=self.temperature,
                      n_members=len(self.members), n_layers=len(self.members[0]), meta=self.meta, inputs=self.inputs)
        np.savez_compressed(path, mean=self.mean.astype(np.float32), std=self.std.astype(np.float32),
                            header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8), **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "StaticModel":
        with np.load(path) as z:
            header = json.loads(bytes(z["header"]).decode())
            if "n_members" not in header:
                raise ValueError(f"{path}: a static model from before issue 12 (one network; leap57 then "
                                 "read the toolbox's angles wrongly); retrain: gesturebot train static")
            members = [[(z[f"W{m}_{i}"], z[f"b{m}_{i}"]) for i in range(header["n_layers"])]
                       for m in range(header["n_members"])]
            return cls(members, z["mean"], z["std"], header["classes"], header["layout"],
                       header["temperature"], header.get("meta"), header.get("inputs"))

    # -- inference
    def prepare(self, X: np.ndarray) -> np.ndarray:
        """Raw layout features -> standardised network input."""
        return (F.INPUT_TRANSFORMS[self.inputs](X) - self.mean) / self.std

    def logits(self, X: np.ndarray) -> np.ndarray:
        """The members' logits, averaged."""
        x = self.prepare(X)
        total = 0.0
        for layers in self.members:
            h = x
            for i, (W, b) in enumerate(layers):
                h = h @ W + b
                if i < len(layers) - 1:
                    np.maximum(h, 0.0, out=h)
            total = total + h
        return total / len(self.members)

    def predict_proba(self, X: np.ndarray, personal=None) -> np.ndarray:
        """Calibrated probabilities; ``personal`` (profile.PersonalTerm) mixes in a person's vote."""
        logits = self.logits(X) / self.temperature
        z = logits - logits.max(axis=1, keepdims=True)
        np.exp(z, out=z)
        z /= z.sum(axis=1, keepdims=True)
        return z if personal is None else personal.blend(logits, z)

    def predict(self, X: np.ndarray, personal=None) -> np.ndarray:
        return self.predict_proba(X, personal).argmax(axis=1)

    def features(self, J, palm, wrist, direction, normal, sign) -> np.ndarray:
        return F.compute(self.layout, J, palm, wrist, direction, normal, sign)


def default_model_path(layout: str = "native") -> Path:
    from runtime.service import data_dir

    return data_dir() / "models" / f"static_{layout}.npz"
