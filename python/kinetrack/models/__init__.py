"""Shipped model weights (tree ensembles as JSON, evaluated by the Rust core) and the one
exporter from scikit-learn that the training scripts use. See MODEL_CARD.md."""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import _core
from ..errors import FormatError

MODEL_DIR = Path(__file__).resolve().parent
FORMAT = "kinetrack-tree-ensemble"


def model_path(name: str) -> Path:
    return MODEL_DIR / f"{name}.json"


@lru_cache(maxsize=8)
def _load_cached(path: str) -> _core.TreeModel:
    p = Path(path)
    if not p.is_file():
        raise FormatError(f"model file {p} does not exist (train it with scripts/train_*.py)")
    return _core.TreeModel(p.read_text())


def load(name_or_path: str | Path) -> _core.TreeModel:
    """A shipped model by name ("falls", "activity") or a model file by path."""
    p = Path(name_or_path)
    if p.suffix != ".json":
        p = model_path(str(name_or_path))
    return _load_cached(str(p.resolve()))


def export_forest(forest, feature_names, metadata: dict | None = None, digits: int = 4) -> dict:
    """A fitted scikit-learn RandomForest/ExtraTrees classifier as the core's JSON model.
    Leaf distributions are normalised and rounded (they are probabilities; 4 digits keep the
    file small and change a prediction by < 1e-4)."""
    trees = []
    for est in forest.estimators_:
        t = est.tree_
        leaf = t.children_left < 0
        value = t.value[:, 0, :]
        value = value / np.maximum(value.sum(axis=1, keepdims=True), 1e-300)
        trees.append(
            {
                "feature": [int(f) if not lf else -2 for f, lf in zip(t.feature, leaf)],
                "threshold": [float(x) if not lf else 0.0 for x, lf in zip(t.threshold, leaf)],
                "left": [int(x) for x in t.children_left],
                "right": [int(x) for x in t.children_right],
                "value": [[_compact(v, digits) for v in row] if lf else [] for row, lf in zip(value, leaf)],
            }
        )
    return {
        "format": FORMAT,
        "feature_names": list(feature_names),
        "classes": [int(c) for c in forest.classes_],
        "trees": trees,
        "metadata": metadata or {},
    }


def _compact(v: float, digits: int):
    r = round(float(v), digits)
    return int(r) if r == int(r) else r


def write(model: dict, path: Path) -> None:
    path.write_text(json.dumps(model, separators=(",", ":")))
