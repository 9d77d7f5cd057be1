"""The static-gesture model at run time: a small MLP evaluated in numpy from saved weights.

Trained with torch (pipelines/training/static.py) and saved as one .npz: layer weights, the input
standardisation, the feature layout it reads, the class names (the static set plus ``none``) and
a softmax temperature fitted on held-out simulated users (temperature scaling), so the
probabilities are calibrated. Numpy inference of a 74-64-64-9 network costs a few microseconds,
well under the 1 ms budget, and needs no torch at run time.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import features as F


class StaticModel:
    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], mean: np.ndarray, std: np.ndarray,
                 classes: list[str], layout: str, temperature: float = 1.0, meta: dict | None = None):
        self.layers = [(np.ascontiguousarray(W, dtype=np.float64), np.asarray(b, dtype=np.float64)) for W, b in layers]
        self.mean = np.asarray(mean, dtype=np.float64)
        self.std = np.asarray(std, dtype=np.float64)
        self.classes = list(classes)
        self.layout = layout
        self.temperature = float(temperature)
        self.meta = meta or {}

    # -- persistence
    def save(self, path: str | Path) -> None:
        arrays = {f"W{i}": W.astype(np.float32) for i, (W, _) in enumerate(self.layers)}
        arrays.update({f"b{i}": b.astype(np.float32) for i, (_, b) in enumerate(self.layers)})
        header = dict(classes=self.classes, layout=self.layout, temperature=self.temperature,
                      n_layers=len(self.layers), meta=self.meta)
        np.savez_compressed(path, mean=self.mean.astype(np.float32), std=self.std.astype(np.float32),
                            header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8), **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "StaticModel":
        with np.load(path) as z:
            header = json.loads(bytes(z["header"]).decode())
            layers = [(z[f"W{i}"], z[f"b{i}"]) for i in range(header["n_layers"])]
            return cls(layers, z["mean"], z["std"], header["classes"], header["layout"],
                       header["temperature"], header.get("meta"))

    # -- inference
    def prepare(self, X: np.ndarray) -> np.ndarray:
        """Raw layout features -> standardised network input."""
        if self.layout == "leap57":
            X = F.wrap_leap57(X)
        return (np.asarray(X, dtype=np.float64) - self.mean) / self.std

    def logits(self, X: np.ndarray) -> np.ndarray:
        h = self.prepare(X)
        for i, (W, b) in enumerate(self.layers):
            h = h @ W + b
            if i < len(self.layers) - 1:
                np.maximum(h, 0.0, out=h)
        return h

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        z = self.logits(X) / self.temperature
        z -= z.max(axis=1, keepdims=True)
        np.exp(z, out=z)
        return z / z.sum(axis=1, keepdims=True)

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.predict_proba(X).argmax(axis=1)

    def features(self, J, palm, wrist, direction, normal, sign) -> np.ndarray:
        return F.compute(self.layout, J, palm, wrist, direction, normal, sign)


def default_model_path(layout: str = "native") -> Path:
    from runtime.service import data_dir

    return data_dir() / "models" / f"static_{layout}.npz"
