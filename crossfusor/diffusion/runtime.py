"""Crossfusor's network on ONNX Runtime, for forecasts at the CPU's speed.

`Crossfusor.set_runtime("onnx")` exports the trained network once (torch's ONNX exporter,
into a temporary folder) and then samples through one ONNX Runtime `InferenceSession` per
network part, one thread each by default. The samplers, the noise and every step around the
network stay as they are in torch, so the samples match torch's to float rounding (the tests
hold them within 1e-3 m).
On the 2-core development machine the U-Net's step for 8 samples took 5 ms on ONNX Runtime
against 16 ms in torch (benchmarks/RESULTS.md, "The environment").

Needs the optional packages ``onnx`` and ``onnxruntime`` (``pip install -e ".[onnx]"``).
"""

from __future__ import annotations

import importlib.util
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch

from crossfusor.data.windows import HIST
from crossfusor.errors import ConfigError

RUNTIMES = ("torch", "onnx")


class _Encode(torch.nn.Module):
    def __init__(self, net: torch.nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, stu, lea, fol):
        c, sigma = self.net.encode(stu, lea, fol)
        return c, sigma, self.net.head(c)


class _Denoise(torch.nn.Module):
    def __init__(self, net: torch.nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, u, k, c):
        return self.net.denoise(u, k, c)


def _session(path: Path, threads: int):
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = threads
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


class OnnxNet:
    """Stands in for a `CrossfusorNet` at inference: `encode`, `denoise`, `prior_mean` and
    `regress` with torch tensors in and out, run by ONNX Runtime.

    Raises:
        ConfigError: when onnx or onnxruntime is not installed.
    """

    def __init__(self, net: torch.nn.Module, threads: int = 1) -> None:
        if any(importlib.util.find_spec(m) is None for m in ("onnx", "onnxruntime")):
            raise ConfigError("runtime 'onnx' needs the onnx and onnxruntime packages: "
                              "pip install -e \".[onnx]\"")
        self.cfg = net.cfg
        self._mu: tuple[torch.Tensor, torch.Tensor] | None = None  # (c, head(c)) of the last encode
        net = net.eval()
        embed = net.cfg.embed
        with tempfile.TemporaryDirectory() as folder, torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the tracer's notes on shape asserts and the GRU
            enc, den = Path(folder) / "encode.onnx", Path(folder) / "denoise.onnx"
            ins = (torch.zeros(2, HIST, 2), torch.zeros(2, HIST, 3), torch.zeros(2, HIST, 3))
            torch.onnx.export(_Encode(net), ins, enc, input_names=["stu", "lea", "fol"],
                              output_names=["c", "sigma", "head"], opset_version=17, dynamo=False,
                              dynamic_axes={n: {0: "batch"} for n in ("stu", "lea", "fol", "c", "sigma", "head")})
            self._encode, self._denoise = _session(enc, threads), None
            if net.cfg.mode == "diffusion":  # the regressor has no U-Net
                ins = (torch.zeros(2, 50), torch.full((2,), 1, dtype=torch.long), torch.zeros(2, embed))
                torch.onnx.export(_Denoise(net), ins, den, input_names=["u", "k", "c"], output_names=["eps"],
                                  opset_version=17, dynamo=False,
                                  dynamic_axes={n: {0: "batch"} for n in ("u", "k", "c", "eps")})
                self._denoise = _session(den, threads)

    def encode(self, stu: torch.Tensor, lea: torch.Tensor, fol: torch.Tensor
               ) -> tuple[torch.Tensor, torch.Tensor]:
        c, sigma, head = (torch.from_numpy(a) for a in self._encode.run(None, {
            "stu": _np(stu), "lea": _np(lea), "fol": _np(fol)}))
        self._mu = (c, head)
        return c, sigma

    def denoise(self, u: torch.Tensor, k: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(self._denoise.run(None, {"u": _np(u), "k": k.cpu().numpy(), "c": _np(c)})[0])

    def regress(self, c: torch.Tensor) -> torch.Tensor:
        if self._mu is None or self._mu[0] is not c:
            raise RuntimeError("OnnxNet.regress reads the head of the last encode only")
        return self._mu[1]

    def prior_mean(self, c: torch.Tensor) -> torch.Tensor:
        if not self.cfg.prior_mean:
            return torch.zeros(c.shape[0], 50, dtype=c.dtype)
        return self.regress(c)


def _np(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().numpy().astype(np.float32, copy=False)
