"""An ensemble of forecasters: their samples pooled into one mixture.

    python -m crossfusor.evaluation.benchmark ... --models crossfusor-ens \
        --checkpoint crossfusor-ens=runs/a.pt+runs/b.pt

For S samples from M members, member k draws S // M of them (the first S % M
members one more), seeded ``seed + k``, so the ensemble costs the same number of
denoising passes as one member (plus M encoder passes). The point forecast, the
mean of the samples, is the members' sample means averaged, each member weighing
the same (where S is not a multiple of M, the pooled samples are shifted so). Deterministic
members (regressors) give one forecast each, and the ensemble their mean.

An ensemble is calibrated as one predictor, at the sample count it is scored
with: ``python -m crossfusor.diffusion.calibration --checkpoint a.pt+b.pt --samples 20 ...``
fits factors on the pooled samples (on top of each member's own) and stores them
in every member's checkpoint under the member set's key (`member_key`), so the same
members joined again load them, and any other set of members does not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crossfusor.data.windows import History
from crossfusor.errors import ConfigError
from crossfusor.predictor import Predictor

#: Where a member's checkpoint meta keeps the factors of the ensembles it belongs to.
ENSEMBLE_CALIBRATION = "ensemble_calibration"
#: A member's meta key: per member set, how each sampler's pooled factors were fitted.
ENSEMBLE_CALIBRATION_RECORDS = "ensemble_calibration_records"


def member_key(paths: list[str | Path]) -> str:
    """The calibration key of an ensemble: its members' file names, sorted, joined by '+'."""
    return "+".join(sorted(Path(p).name for p in paths))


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
        self.spread_scale: dict[str, list[float]] = {}  # sampler spec -> [50], the pooled band
        self.calibration_records: dict[str, dict] = {}  # sampler spec -> how its pooled band was fitted

    @property
    def least_samples(self) -> int:  # type: ignore[override]
        return len(self.members) if self.stochastic else 1

    @classmethod
    def from_files(cls, members: list[Predictor], paths: list[str | Path],
                   name: str = "ensemble") -> Ensemble:
        """An ensemble of members loaded from `paths`, with the pooled-band factors that
        calibration stored for exactly this set of members (none if it never ran), and how
        they were fitted."""
        ens = cls(members, name=name)
        key = member_key(paths)

        def stored(meta_key: str) -> dict | None:
            found = [(getattr(m, "meta", None) or {}).get(meta_key, {}).get(key) for m in members]
            return found[0] if found[0] and all(f == found[0] for f in found) else None

        ens.spread_scale = {k: [float(x) for x in v] for k, v in (stored(ENSEMBLE_CALIBRATION) or {}).items()}
        ens.calibration_records = dict(stored(ENSEMBLE_CALIBRATION_RECORDS) or {})
        return ens

    def save_calibration(self, paths: list[str | Path], record: dict | None = None,
                         fitted: list[str] | None = None) -> None:
        """Store `spread_scale` in every member's checkpoint (rewritten in place), with
        `record` (`crossfusor.diffusion.calibration.calibration_record`: how they were fitted)
        for the samplers `fitted` now; the records of samplers fitted before are kept."""
        key = member_key(paths)
        if record is not None:  # as `from_files` would read them back
            self.calibration_records.update({spec: record for spec in fitted or []})
        for m, path in zip(self.members, paths, strict=True):
            m.meta.setdefault(ENSEMBLE_CALIBRATION, {})[key] = dict(self.spread_scale)
            if record is not None:
                records = m.meta.setdefault(ENSEMBLE_CALIBRATION_RECORDS, {})
                records[key] = {**records.get(key, {}), **{spec: record for spec in fitted or []}}
            m.save(path)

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

    def set_runtime(self, runtime: str, threads: int = 1) -> Ensemble:
        """Run every member's network in `runtime` (see `Crossfusor.set_runtime`)."""
        if not all(hasattr(m, "set_runtime") for m in self.members):
            raise ValueError(f"{self.name}: not every member runs outside torch")
        for m in self.members:
            m.set_runtime(runtime, threads)
        return self

    @property
    def runtime(self) -> str:
        return self._shared("runtime")

    def _shared(self, attr: str):
        values = {repr(getattr(m, attr, None)) for m in self.members}
        if len(values) != 1:
            raise AttributeError(f"{self.name}: members differ in {attr} ({', '.join(sorted(values))})")
        return getattr(self.members[0], attr)

    @property
    def sampler_spec(self) -> str:
        return self._shared("sampler_spec")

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
    def fitted_samples(self) -> int | None:
        """The sample count the pooled factors of the current sampler were fitted at; None if
        it has none, or its record does not say. Only the pool's own factors count: a pool
        without them shows its members' bands, which need 2 samples a member."""
        spec = self.sampler_spec
        if spec not in self.spread_scale:
            return None
        return (self.calibration_records.get(spec) or {}).get("samples")

    @property
    def diffusion_steps(self) -> int:
        """The members' diffusion steps (members of other widths may share them).

        Raises:
            ConfigError: if the members were trained with other step counts (no one sampler
                spec is checked against them all).
        """
        steps = sorted({getattr(m, "diffusion_steps") for m in self.members})
        if len(steps) != 1:
            raise ConfigError(f"{self.name}: its members were trained with other diffusion steps "
                              f"({', '.join(map(str, steps))}); an ensemble's members share them",
                              field="diffusion_steps")
        return steps[0]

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
            raise ConfigError(f"num_samples {num_samples}: {self.name}'s samples are shared among its {m} "
                              f"members; ask for at least {m}", field="num_samples")
        counts = [num_samples // m + (k < num_samples % m) for k in range(m)]
        draws = [member.predict(history, n, seed + k) for k, (member, n)
                 in enumerate(zip(self.members, counts))]
        pooled = np.concatenate(draws, axis=1)
        # every member weighs the same in the point forecast, however the samples were shared
        mean = np.mean([d.mean(axis=1, keepdims=True) for d in draws], axis=0)
        pooled = pooled + (mean - pooled.mean(axis=1, keepdims=True))
        scale = self.spread_scale.get(self.sampler_spec)
        if scale is not None and num_samples > 1:  # the pooled band, around the unchanged mean
            pooled = mean + np.asarray(scale, dtype=pooled.dtype) * (pooled - mean)
        return pooled
