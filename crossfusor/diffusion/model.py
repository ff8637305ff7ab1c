"""Crossfusor as a `Predictor`: features and standardisation, training, sampling and
checkpoints (the shipped checkpoints are listed in `crossfusor.registry`).

    >>> model = crossfusor.load_pretrained()
    >>> samples = model.predict(windows.history(), num_samples=20, seed=0)  # [N, 20, 50] (m)

What the network forecasts: the study vehicle's future positions as a residual
over constant-velocity extrapolation, standardised per future frame,
y = (x_fut - v_last t) / s_t (s_t the train split's residual spread at t). The
map is fixed and invertible given the history, so it changes nothing of what is
predicted, only the scale the diffusion works at (positions grow to ~150 m in
5 s; the residuals are a few metres).

Where the samples are centred (`set_centre`, stored in the checkpoint): "samples" leaves
them as drawn, so the point forecast (their mean) carries the Monte-Carlo noise of a few
samples; "prior-mean" shifts each window's samples so that their mean is the network's
prior mean mu, the mean they converge to as their number grows. Either
way the spread is the samples' own, calibrated per sampler and centre.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from crossfusor.baselines.idm import PARAMS as IDM_PARAMS
from crossfusor.checkpoint import load_checkpoint, load_state, save_checkpoint
from crossfusor.data.augment import Augmentation, perturb, perturb_scored, perturb_windows
from crossfusor.data.windows import FUT, History, PlatoonWindows, future_times
from crossfusor.diffusion.bands import SpreadBand
from crossfusor.diffusion.calibration import calibration_records
from crossfusor.diffusion.config import CrossfusorConfig
from crossfusor.diffusion.network import CrossfusorNet, diffusion_loss, regression_loss
from crossfusor.diffusion.runtime import RUNTIMES, OnnxNet
from crossfusor.diffusion.sampling import ddim_sample, ddpm_sample
from crossfusor.diffusion.schedule import DiffusionSchedule
from crossfusor.errors import CheckpointError, ConfigError
from crossfusor.evaluation.metrics import point_errors
from crossfusor.predictor import Predictor
from crossfusor.training import (TrainConfig, TrainLog, distributed, resolve_device, seed_everything,
                                 train_loop)

SAMPLERS = ("ddim", "ddpm")
CENTRES = ("samples", "prior-mean")
ROLE_SERIES = ((1, (("x", 1), ("v", 1))),  # study: position, speed
               (0, (("x", 0), ("v", 0), ("gap", 0))),  # leader: position, speed, gap to study
               (2, (("x", 2), ("v", 2), ("gap", 1))))  # follower: position, speed, gap to study


def raw_features(h: History) -> np.ndarray:
    """[N, 30, 8]: study x, v; leader x, v, gap; follower x, v, gap (m, m/s)."""
    cols = [getattr(h, name)[:, idx] for _, series in ROLE_SERIES for name, idx in series]
    return np.stack(cols, axis=-1)


def _validation_subset(val: PlatoonWindows, config: TrainConfig) -> tuple[History, np.ndarray]:
    """The seeded subset of `config.val_windows` windows scored each epoch: (history, future)."""
    rng = np.random.default_rng(config.seed)
    sub = val.subset(np.sort(rng.choice(len(val), min(config.val_windows, len(val)), replace=False)))
    return sub.history(), sub.future


class Crossfusor(Predictor):
    """The diffusion forecaster (or its deterministic regressor ablation).

    Args:
        config: the network; defaults are the paper's Table I.
        sampler: "ddim" (few-step, deterministic given the start noise) or
            "ddpm" (all K ancestral steps).
        sampler_steps: DDIM steps.
        device: "auto", "cpu" or "cuda".
    """

    name = "crossfusor"

    def __init__(self, config: CrossfusorConfig | None = None, sampler: str = "ddim",
                 sampler_steps: int = 10, device: str = "auto") -> None:
        self.config = config or CrossfusorConfig()
        self.device = resolve_device(device)
        self.net = CrossfusorNet(self.config).to(self.device)
        self.schedule = DiffusionSchedule(self.config.steps, self.config.beta_start,
                                          self.config.beta_end)
        self.set_sampler(sampler, sampler_steps)
        self.centre = "samples"
        self.runtime, self._onnx = "torch", None
        self.stats: dict[str, list[float]] | None = None
        self.meta: dict[str, Any] = {}
        self.spread_scale: dict[str, list[float]] = {}  # sampler spec -> [50] (calibration)
        self.spread_band: dict[str, SpreadBand] = {}  # sampler spec -> scale and floor, in its place
        self.log: TrainLog | None = None

    @property
    def stochastic(self) -> bool:  # type: ignore[override]
        return self.config.mode == "diffusion"

    @property
    def diffusion_steps(self) -> int:
        """The diffusion steps it was trained with: the most a sampler may take."""
        return self.config.steps

    @property
    def fitted_samples(self) -> int | None:
        """The sample count the current sampler's band (or factors) was fitted at; None if it
        has none, or its record does not say. Fewer samples give a narrower band than fitted."""
        spec = self.sampler_spec
        if spec not in self.spread_band and spec not in self.spread_scale:
            return None
        return (calibration_records(self.meta).get(spec) or {}).get("samples")

    @property
    def needs_fit(self) -> bool:  # type: ignore[override]
        return self.stats is None

    def set_sampler(self, sampler: str, steps: int = 10) -> Crossfusor:
        if sampler not in SAMPLERS:
            raise ConfigError(f"sampler must be one of {SAMPLERS}, got {sampler!r}", field="sampler")
        if not 1 <= steps <= self.config.steps:
            raise ConfigError(f"sampler_steps must be in 1..{self.config.steps}, got {steps}", field="sampler_steps")
        self.sampler, self.sampler_steps = sampler, steps
        return self

    def set_centre(self, centre: str) -> Crossfusor:
        """Centre each window's samples on their own mean ("samples") or on the prior mean
        mu ("prior-mean"); see the module's docstring."""
        if centre not in CENTRES:
            raise ConfigError(f"centre must be one of {CENTRES}, got {centre!r}", field="centre")
        self.centre = centre
        return self

    def set_runtime(self, runtime: str, threads: int = 1) -> Crossfusor:
        """Sample with the network in torch ("torch", the default) or on ONNX Runtime
        ("onnx", `crossfusor.diffusion.runtime`: exported once, here; CPU only). The samples
        are the same to float rounding; training always runs in torch."""
        if runtime not in RUNTIMES:
            raise ConfigError(f"runtime must be one of {RUNTIMES}, got {runtime!r}", field="runtime")
        if runtime == "onnx" and self.device.type != "cpu":
            raise ConfigError(f"runtime 'onnx' runs on the CPU; this model is on {self.device}", field="runtime")
        self.runtime = runtime
        self._onnx = OnnxNet(self.net, threads) if runtime == "onnx" else None
        return self

    @property
    def inference_net(self) -> Any:
        """What samples: the torch network, or its ONNX Runtime stand-in (`set_runtime`)."""
        return self._onnx if self._onnx is not None else self.net

    @property
    def sampler_spec(self) -> str:
        """The calibration key: "ddpm" or "ddimN", with "+mu" when centred on the prior mean."""
        base = "ddpm" if self.sampler == "ddpm" else f"ddim{self.sampler_steps}"
        return base + ("+mu" if self.centre == "prior-mean" else "")

    # -- features ---------------------------------------------------------------------------

    def _fit_stats(self, train: PlatoonWindows, progress: bool = False, augment: Augmentation | None = None,
                   seed: int = 0) -> None:
        """Input and target standardisation. With `augment`, of the windows as training perturbs
        them (one seeded draw): a perturbation that moves the future's frame (`Perturbed.shift`)
        widens the target's spread at the first frames far beyond the clean residuals'."""
        seen = perturb_windows(train, augment, seed) if augment is not None else train
        h = seen.history()
        f = raw_features(h).reshape(-1, 8).astype(np.float64)
        self.stats = {"feat_mean": f.mean(0).tolist(), "feat_std": (f.std(0) + 1e-3).tolist()}
        if self.config.anchor == "idm":  # the physical model, fitted on the windows as recorded
            from crossfusor.baselines.idm import fit_params

            self.stats["idm_params"] = fit_params(train, progress=progress)
        resid = seen.future - self._anchor(h)
        self.stats["resid_std"] = (resid.std(0) + 1e-3).tolist()

    def _anchor(self, h: History) -> np.ndarray:
        """[N, 50] (m) the physical forecast the residual is taken over (`config.anchor`)."""
        if self.config.anchor == "cv":
            return h.v[:, 1, -1][:, None] * future_times()[None]
        from crossfusor.baselines.idm import IDM

        return IDM(self.stats["idm_params"]).predict(h)[:, 0]

    def _history_tensors(self, h: History) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return tuple(torch.as_tensor(a, dtype=torch.float32, device=self.device)
                     for a in (h.x, h.v, h.gap))

    def _standardise(self, x: torch.Tensor, v: torch.Tensor, gap: torch.Tensor
                     ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Histories in `History`'s layout -> the standardised inputs of the study, leader
        and follower encoders ([N, 30, 2], [N, 30, 3], [N, 30, 3]; `raw_features`' order)."""
        series = {"x": x, "v": v, "gap": gap}
        f = torch.stack([series[name][:, idx] for _, cols in ROLE_SERIES for name, idx in cols], dim=-1)
        mean, std = (torch.tensor(self.stats[k], dtype=f.dtype, device=f.device)
                     for k in ("feat_mean", "feat_std"))
        f = (f - mean) / std
        return f[..., :2], f[..., 2:5], f[..., 5:8]

    def _inputs(self, h: History) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return self._standardise(*self._history_tensors(h))

    def _targets(self, w: PlatoonWindows) -> torch.Tensor:
        """[N, 50] the standardised residuals of `w`'s futures over their anchor."""
        return self._target_batch(*self._history_tensors(w.history()), self._future_tensor(w))

    def _future_tensor(self, w: PlatoonWindows) -> torch.Tensor:
        return torch.as_tensor(w.future, dtype=torch.float32, device=self.device)

    def _target_batch(self, x: torch.Tensor, v: torch.Tensor, gap: torch.Tensor, future: torch.Tensor
                      ) -> torch.Tensor:
        """Standardised residuals of the futures `future` (m) over the anchor of the histories
        (x, v, gap) the model sees. Where those are perturbed, `future` is in their frame
        (`Perturbed.seen_future`), and the anchor is theirs: it is what the model sees at
        prediction, so a perturbed speed or last position must move the target too."""
        if self.config.anchor == "cv":
            t = torch.as_tensor(future_times(), dtype=future.dtype, device=future.device)
            anchor = v[:, 1, -1:] * t[None]
        else:
            h = History(*(np.ascontiguousarray(u.detach().cpu().numpy(), dtype=np.float64) for u in (x, v, gap)))
            anchor = torch.as_tensor(self._anchor(h), dtype=future.dtype, device=future.device)
        std = torch.as_tensor(self.stats["resid_std"], dtype=future.dtype, device=future.device)
        return (future - anchor) / std

    def _positions(self, y: np.ndarray, h: History) -> np.ndarray:
        """y [N, S, 50] standardised residuals -> positions (m)."""
        return self._anchor(h)[:, None] + y * np.array(self.stats["resid_std"])

    # -- training ---------------------------------------------------------------------------

    def fit(self, train: PlatoonWindows, val: PlatoonWindows | None = None,
            config: TrainConfig | None = None, *, progress: bool = True,
            log_csv: str | Path | None = None, checkpoint: str | Path | None = None,
            meta: dict[str, Any] | None = None, warm_start: bool = False,
            augment: Augmentation | None = None, val_perturb: Augmentation | None = None,
            verbose: bool = True) -> Crossfusor:
        """Train on `train`; keep the epoch with the lowest validation RMSE at 5 s.

        Args:
            config: the run's settings (`TrainConfig`), kept in the checkpoint's meta
                as "train".
            checkpoint: written each time validation improves.
            meta: provenance stored in the checkpoint (data, split...).
            warm_start: continue from the current weights and statistics (a
                loaded checkpoint) instead of a fresh network. The starting weights
                are validated first and kept unless an epoch scores better.
            augment: perturb every batch's histories (`crossfusor.data.augment`), kept in
                the checkpoint's meta as "augment".
            val_perturb: validate on the val windows as recorded and with their histories
                perturbed so (once, seeded; their futures seen from the perturbed last
                position, `crossfusor.data.augment.Perturbed`): the score is the mean of the
                two RMSEs at 5 s.
                Kept in the meta as "val_perturb".
        """
        config = config or TrainConfig()
        self.set_runtime("torch")  # a stale export would sample the old weights
        augment = augment if augment is not None and augment.active else None
        val_perturb = val_perturb if val_perturb is not None and val_perturb.active else None
        if augment is not None and augment.noisy_future:
            raise ConfigError("augment: noisy_future perturbs the scored future, not a training input; "
                              "use it in val_perturb or a benchmark's --perturb", field="noisy_future")
        seed = config.seed
        seed_everything(seed)
        self.spread_scale, self.spread_band = {}, {}  # fitted to the old weights: calibrate anew
        if not (warm_start and self.stats is not None):
            self.net = CrossfusorNet(self.config).to(self.device)
            self._fit_stats(train, augment=augment, seed=seed)
        # the last member of a batch: its standardised targets, or with perturbations its futures
        # (m), whose targets follow the perturbed histories (`_target_batch`)
        data = (*self._history_tensors(train.history()),
                self._targets(train) if augment is None else self._future_tensor(train))
        vh, vf = _validation_subset(val if val is not None and len(val) else train, config)
        views = [(vh, vf)]
        if val_perturb is not None:
            views.append(perturb_scored(vh, vf, val_perturb, seed))
        self.meta = {**(meta or {}), "train": config.to_dict(),
                     "augment": augment.to_dict() if augment else None,
                     "val_perturb": val_perturb.to_dict() if val_perturb else None}

        def loss_fn(batch, gen):
            x, v, gap, y = batch
            if augment is not None:
                p = perturb(x, v, gap, augment, gen)
                x, v, gap = p.x, p.v, p.gap
                y = self._target_batch(x, v, gap, p.seen_future(y))
            stu, lea, fol = self._standardise(x, v, gap)
            if self.config.mode == "regressor":
                return regression_loss(self.net, stu, lea, fol, y)
            return diffusion_loss(self.net, self.schedule, stu, lea, fol, y, generator=gen)

        def validate() -> float:
            return float(np.mean([point_errors(self._predict(h, config.val_samples, seed).mean(axis=1),
                                               f)["rmse"][-1] for h, f in views]))

        def on_epoch(epoch: int, log: TrainLog, improved: bool) -> None:
            if improved and checkpoint is not None:
                self.meta["val_rmse_5s_m"] = log.best_score
                self.meta["best_epoch"] = epoch + 1
                self.save(checkpoint)

        # A warm start is scored first, so that epochs which make it worse are not kept
        # (best_epoch 0 in the meta then means the starting weights).
        start_log = TrainLog(best_score=distributed.on_main(validate), best_epoch=-1) if warm_start else None
        if start_log is not None and verbose and distributed.current().main:
            print(f"{self.config.mode} starting weights: val {start_log.best_score:.4f}", flush=True)
        self.log = train_loop(self.net, loss_fn, data, validate, config,
                              progress=progress, desc=self.config.mode, log_csv=log_csv,
                              on_epoch=on_epoch, verbose=verbose, log=start_log)
        self.meta.update(val_rmse_5s_m=self.log.best_score, best_epoch=self.log.best_epoch + 1)
        return self

    # -- prediction -------------------------------------------------------------------------

    def _predict(self, history: History, num_samples: int, seed: int) -> np.ndarray:
        if self.stats is None:
            raise RuntimeError("Crossfusor must be fitted or loaded before predict")
        self.net.eval()
        s = num_samples if self.stochastic else 1
        gen = torch.Generator(device=self.device).manual_seed(seed)
        chunk = max(1, 16384 // s)
        out = []
        with torch.inference_mode():
            stu, lea, fol = self._inputs(history)
            for i in tqdm(range(0, len(history), chunk), desc=f"{self.name} predict", leave=False,
                          disable=not self.show_progress, unit="batch"):
                out.append(self._sample(stu[i:i + chunk], lea[i:i + chunk], fol[i:i + chunk], s, gen))
        y = self._positions(np.concatenate(out), history)
        band = self.spread_band.get(self.sampler_spec)
        return band.apply(y, history) if band is not None and s > 1 else y

    def _sample(self, stu, lea, fol, s: int, gen: torch.Generator) -> np.ndarray:
        net = self.inference_net
        c, sigma = net.encode(stu, lea, fol)
        n = c.shape[0]
        if self.config.mode == "regressor":
            return net.regress(c).cpu().numpy()[:, None]
        c_rep = c.repeat_interleave(s, dim=0)
        eps_fn = lambda u, k: net.denoise(u, k, c_rep)  # noqa: E731
        shape = (n * s, FUT)
        if self.sampler == "ddpm":
            u0 = ddpm_sample(eps_fn, self.schedule, shape, gen, self.device)
        else:
            u0 = ddim_sample(eps_fn, self.schedule, shape, gen, self.device, self.sampler_steps)
        u0 = u0.view(n, s, FUT)
        if self.centre == "prior-mean":
            u0 = u0 - u0.mean(dim=1, keepdim=True)
        y = (net.prior_mean(c)[:, None] + u0 * sigma[:, None]).cpu().numpy()
        scale = self.spread_scale.get(self.sampler_spec)
        if scale is not None and s > 1 and self.sampler_spec not in self.spread_band:
            # calibrated spread around the unchanged mean (a band, if fitted, is applied instead)
            mean = y.mean(axis=1, keepdims=True)
            y = mean + np.asarray(scale, dtype=y.dtype) * (y - mean)
        return y

    def noise_scale(self, history: History) -> np.ndarray:
        """[N, 50] the prior's standard deviation in metres, per future frame."""
        with torch.inference_mode():
            _, sigma = self.inference_net.encode(*self._inputs(history))
        return sigma.cpu().numpy() * np.array(self.stats["resid_std"])

    # -- checkpoints ------------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        return save_checkpoint(path, "crossfusor", self.config.to_dict(), self.net.state_dict(),
                               stats=self.stats, meta=self.meta, spread_scale=self.spread_scale,
                               spread_band={k: b.to_dict() for k, b in self.spread_band.items()},
                               centre=self.centre)

    @classmethod
    def load(cls, path: str | Path, device: str = "auto", **kwargs: Any) -> Crossfusor:
        """Load a checkpoint; CheckpointError on a corrupt file or a config mismatch."""
        payload = load_checkpoint(path, "crossfusor")
        try:
            config = CrossfusorConfig.from_dict(payload["config"])
        except (TypeError, ValueError) as exc:
            raise CheckpointError(f"{path}: config does not fit this build ({exc})") from exc
        model = cls(config, device=device, **kwargs)
        load_state(model.net, payload["state_dict"], path)
        stats = payload.get("stats")
        if not stats or any(len(stats.get(k, [])) != n for k, n in
                            (("feat_mean", 8), ("feat_std", 8), ("resid_std", FUT))):
            raise CheckpointError(f"{path}: missing or malformed normalisation statistics")
        if config.anchor == "idm" and sorted(stats.get("idm_params") or {}) != sorted(IDM_PARAMS):
            raise CheckpointError(f"{path}: an IDM-anchored model without its IDM parameters")
        model.stats, model.meta = stats, dict(payload.get("meta") or {})
        model.spread_scale = {str(k): [float(x) for x in v]
                              for k, v in (payload.get("spread_scale") or {}).items()}
        if any(len(v) != FUT for v in model.spread_scale.values()):
            raise CheckpointError(f"{path}: malformed spread calibration")
        try:
            model.spread_band = {str(k): SpreadBand.from_dict(v)
                                 for k, v in (payload.get("spread_band") or {}).items()}
        except (ConfigError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{path}: malformed spread band ({exc})") from None
        centre = payload.get("centre", "samples")  # a checkpoint without one samples on its own mean
        if centre not in CENTRES:
            raise CheckpointError(f"{path}: unknown sample centre {centre!r} (expected one of {CENTRES})")
        return model.set_centre(centre)

