"""An ensemble of forecasters: their samples pooled into one mixture.

    python -m crossfusor.benchmark ... --models crossfusor-ens \
        --checkpoint crossfusor-ens=runs/a.pt+runs/b.pt

For S samples from M members, member k draws S // M of them (the first S % M
members one more), seeded ``seed + k``, so the ensemble costs the same number of
denoising passes as one member (plus M encoder passes). The point forecast, the
mean of the samples, is then the members' sample means averaged. Deterministic
members (regressors) give one forecast each, and the ensemble their mean.
"""

from __future__ import annotations

import numpy as np

from crossfusor.predictor import Predictor
from crossfusor.windows import History


class Ensemble(Predictor):
    """Members' samples pooled (stochastic members) or averaged (deterministic)."""

    def __init__(self, members: list[Predictor], name: str = "ensemble") -> None:
        if len(members) < 2:
            raise ValueError(f"an ensemble needs at least 2 members, got {len(members)}")
        kinds = {m.stochastic for m in members}
        if len(kinds) != 1:
            raise ValueError("ensemble members must all be stochastic or all deterministic, got "
                             + ", ".join(f"{m.name} ({'stochastic' if m.stochastic else 'deterministic'})"
                                         for m in members))
        self.members, self.name = list(members), name
        self.stochastic = kinds.pop()

    def _predict(self, history: History, num_samples: int, seed: int) -> np.ndarray:
        if not self.stochastic:
            return np.mean([m.predict(history, 1, seed + k) for k, m in enumerate(self.members)],
                           axis=0)
        m = len(self.members)
        if num_samples < m:
            raise ValueError(f"{self.name}: {num_samples} samples cannot be shared among {m} "
                             f"members; ask for at least {m}")
        counts = [num_samples // m + (k < num_samples % m) for k in range(m)]
        return np.concatenate([member.predict(history, n, seed + k) for k, (member, n)
                               in enumerate(zip(self.members, counts))], axis=1)
