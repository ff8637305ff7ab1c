"""An ensemble of forecasters: their samples pooled into one mixture.

    python -m crossfusor.benchmark ... --models crossfusor-ens \
        --checkpoint crossfusor-ens=runs/a.pt+runs/b.pt

For S samples from M members, member k draws S // M of them (the first S % M
members one more), seeded ``seed + k``, so the ensemble costs the same number of
denoising passes as one member (plus M encoder passes). The point forecast, the
mean of the samples, is then the members' sample means averaged. Deterministic
members (regressors) give one forecast each, and the ensemble their mean.

The shipped NGSIM-only forecaster (``crossfusor.load_pretrained(which="ngsim")``)
is one: four training seeds of the default recipe, each calibrated on the val part.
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

    # -- the sampler, set on every member (the env and the benchmark set it by name) --------

    def set_sampler(self, sampler: str, steps: int = 10) -> Ensemble:
        """Set every member's sampler (see `Crossfusor.set_sampler`)."""
        if not all(hasattr(m, "set_sampler") for m in self.members):
            raise ValueError(f"{self.name}: not every member has a sampler to set")
        for m in self.members:
            m.set_sampler(sampler, steps)
        return self

    def set_centre(self, centre: str) -> Ensemble:
        """Set every member's sample centre (see `Crossfusor.set_centre`)."""
        if not all(hasattr(m, "set_centre") for m in self.members):
            raise ValueError(f"{self.name}: not every member has a sample centre to set")
        for m in self.members:
            m.set_centre(centre)
        return self

    def _shared(self, attr: str):
        values = {repr(getattr(m, attr, None)) for m in self.members}
        if len(values) != 1:
            raise AttributeError(f"{self.name}: members differ in {attr} ({', '.join(sorted(values))})")
        return getattr(self.members[0], attr)

    @property
    def sampler(self) -> str:
        return self._shared("sampler")

    @property
    def sampler_steps(self) -> int:
        return self._shared("sampler_steps")

    @property
    def centre(self) -> str:
        return self._shared("centre")

    @property
    def config(self):
        return self._shared("config")

    @property
    def meta(self) -> dict:
        """What trained the members: the first member's record, with every member's seed."""
        if not all(isinstance(getattr(m, "meta", None), dict) for m in self.members):
            raise AttributeError(f"{self.name}: not every member records how it was trained")
        return {**self.members[0].meta, "seed": [m.meta.get("seed") for m in self.members],
                "members": len(self.members)}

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
