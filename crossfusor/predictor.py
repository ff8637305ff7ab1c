"""The one interface every forecaster shares: baselines, V-LSTM and Crossfusor.

    >>> p = ConstantVelocity()
    >>> samples = p.predict(windows.history(), num_samples=1, seed=0)  # [N, 1, 50] (m)

`predict` checks what comes in (shapes, NaN) and what goes out, so a model
never hands back a NaN forecast unnoticed.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np

from crossfusor.data.windows import FUT, History

if TYPE_CHECKING:
    from crossfusor.data.windows import PlatoonWindows


class Predictor(ABC):
    """Forecasts the study vehicle's next 5 s from a platoon's last 3 s.

    Subclasses set `name`, implement `_predict`, and override `fit` when they
    have parameters to learn from the train split.
    """

    name: str = "predictor"
    stochastic: bool = False  # True when samples differ from each other
    needs_fit: bool = False
    #: show a progress bar over the batches of a long `predict` (the benchmark sets it)
    show_progress: bool = False

    @property
    def least_samples(self) -> int:
        """The fewest samples a `predict` call may ask for (an ensemble shares them among its
        members)."""
        return 1

    def fit(self, train: PlatoonWindows, val: PlatoonWindows | None = None, seed: int = 0,
            progress: bool = True) -> Predictor:
        """Learn parameters from training windows; returns self."""
        return self

    def predict(self, history: History, num_samples: int = 1, seed: int = 0) -> np.ndarray:
        """Forecast the study vehicle's future positions.

        Args:
            history: N windows' observed 30 frames (see `History`).
            num_samples: samples per window; deterministic predictors repeat
                their single forecast only when asked for more than one.
            seed: seeds the sampler; the same seed gives the same samples.

        Returns:
            [N, S, 50] float32 (m), relative to the study's last observed
            position; S = num_samples for stochastic predictors, else 1.

        Raises:
            ValueError: on wrong shapes, non-finite history, or a model output
                that is not finite.
        """
        if not isinstance(history, History):
            raise ValueError(f"history must be a History, got {type(history).__name__}")
        if num_samples < 1:
            raise ValueError(f"num_samples must be >= 1, got {num_samples}")
        history.check_finite()
        n = len(history)
        if n == 0:
            return np.zeros((0, num_samples if self.stochastic else 1, FUT), np.float32)
        out = np.asarray(self._predict(history, num_samples, seed), dtype=np.float32)
        s = num_samples if self.stochastic else 1
        if out.shape != (n, s, FUT):
            raise RuntimeError(f"{self.name} returned {out.shape}, expected {(n, s, FUT)}")
        if not np.all(np.isfinite(out)):
            raise RuntimeError(f"{self.name} produced a non-finite forecast")
        return out

    @abstractmethod
    def _predict(self, history: History, num_samples: int, seed: int) -> np.ndarray:
        """[N, S, 50] (m), inputs already checked."""
