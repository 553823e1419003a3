"""A recogniser's confidence as the probability that its reading is right.

A logistic model over the features a backend has (`Recognition.features`: Moonshine's search
score and deficit, pocketsphinx's phone-loop confidence, whether the two agree), fitted on
a calibration corpus of its own (benchmarks/speech_confidence.py) and judged
by its expected calibration error on held-out clips.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class Logistic:
    """P(right) = logistic(bias + sum of weight * feature); a missing feature counts 0."""

    weights: tuple[tuple[str, float], ...]
    bias: float

    def __call__(self, features: Mapping[str, float]) -> float:
        z = self.bias + sum(w * features.get(name, 0.0) for name, w in self.weights)
        return 1.0 / (1.0 + math.exp(-max(min(z, 50.0), -50.0)))


def fit_logistic(rows: Sequence[Mapping[str, float]], right: Sequence[bool],
                 names: Sequence[str], l2: float = 1e-3) -> Logistic:
    """The maximum-likelihood logistic model of `right` on the named features (a little L2
    on the weights, so that a feature that separates the set perfectly stays finite)."""
    from scipy.optimize import minimize

    x = np.array([[r.get(n, 0.0) for n in names] for r in rows], dtype=np.float64)
    y = np.asarray(right, dtype=np.float64)
    mu, sd = x.mean(axis=0), x.std(axis=0) + 1e-9  # fitted on standardised features

    def loss(theta: np.ndarray) -> tuple[float, np.ndarray]:
        z = theta[0] + ((x - mu) / sd) @ theta[1:]
        p = 1.0 / (1.0 + np.exp(-z))
        nll = float(np.sum(np.logaddexp(0.0, z) - y * z)) + l2 * len(y) * float(
            theta[1:] @ theta[1:])
        g = np.concatenate([[np.sum(p - y)], ((x - mu) / sd).T @ (p - y)])
        g[1:] += 2 * l2 * len(y) * theta[1:]
        return nll, g

    theta = minimize(loss, np.zeros(len(names) + 1), jac=True, method="L-BFGS-B").x
    w = theta[1:] / sd
    return Logistic(tuple(zip(names, (float(v) for v in w), strict=True)),
                    float(theta[0] - w @ mu))


def expected_calibration_error(p: ArrayLike, right: ArrayLike, bins: int = 10) -> float:
    """The clip-weighted mean gap between confidence and accuracy over equal-width bins."""
    p, y = np.asarray(p, dtype=np.float64), np.asarray(right, dtype=np.float64)
    which = np.minimum((p * bins).astype(int), bins - 1)
    gaps = [abs(p[which == b].mean() - y[which == b].mean()) * np.sum(which == b)
            for b in range(bins) if np.any(which == b)]
    return float(np.sum(gaps) / max(p.size, 1))
