"""Data-parallel training under torchrun: two CPU ranks (gloo) on a tiny data set."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import torch.multiprocessing as mp

from crossfusor import save_platoons
from crossfusor.diffusion.model import Crossfusor
from crossfusor.training import distributed
from tests.test_baselines import cv_platoons

ROOT = Path(__file__).resolve().parents[1]


def _torchrun(tmp_path: Path, out: Path, *flags: str) -> subprocess.CompletedProcess:
    data = tmp_path / "p.npz"
    if not data.exists():
        save_platoons(cv_platoons(n=30, frames=100), data)
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
           str(ROOT / "train_predictor.py"), "--data", str(data), "--epochs", "2", "--max-train-windows", "128",
           "--val-windows", "8", "--val-samples", "1", "--no-calibration", "--seed", "0", "--no-progress",
           "--out", str(out), *flags]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


def test_two_ranks_train_in_step_write_one_checkpoint_and_repeat_with_the_seed(tmp_path):
    runs = []
    for k in range(2):
        out = tmp_path / f"run{k}" / "cf.pt"
        done = _torchrun(tmp_path, out)
        assert done.returncode == 0, done.stderr[-2000:]
        assert done.stdout.count("training crossfusor on") == 1  # rank 0 alone logs
        runs.append(out)
    meta = Crossfusor.load(runs[0], device="cpu").meta
    assert meta["world_size"] == 2
    a, b = meta["rank_parameter_checksums"]
    assert a == b  # the ranks hold the same parameters at the end
    assert sorted(p.name for p in runs[0].parent.iterdir()) == ["cf.csv", "cf.pt"]
    first, again = (torch.load(p, map_location="cpu", weights_only=True)["state_dict"] for p in runs)
    assert all(torch.equal(first[k], again[k]) for k in first)  # same seed, same world size, same weights


def test_a_batch_the_ranks_cannot_share_is_refused(tmp_path):
    done = _torchrun(tmp_path, tmp_path / "x" / "cf.pt", "--batch-size", "63")
    assert done.returncode != 0
    assert "--batch-size 63 is not a multiple of the 2 ranks" in done.stderr
    assert not (tmp_path / "x").exists()


def _rank(rank: int, init: str, results: dict) -> None:
    torch.distributed.init_process_group("gloo", init_method=init, rank=rank, world_size=2)
    try:
        torch.manual_seed(0)
        net = torch.nn.Linear(3, 2)
        distributed.check_in_step(net)  # the same seed: in step
        assert distributed.on_main(lambda: 1.5 if distributed.current().main else 0.0) == 1.5
        if rank == 1:
            with torch.no_grad():
                net.weight[0, 0] += 1e-3
        try:
            distributed.check_in_step(net)
            results[rank] = "no error"
        except RuntimeError as exc:
            results[rank] = str(exc)
    finally:
        torch.distributed.destroy_process_group()


def test_ranks_out_of_step_are_caught(tmp_path):
    results = mp.Manager().dict()
    mp.spawn(_rank, args=(f"file://{tmp_path / 'rendezvous'}", results), nprocs=2, join=True)
    assert all("parameters differ" in results[r] for r in (0, 1)), dict(results)


def test_a_single_process_is_one_rank():
    if distributed.launched():
        pytest.skip("the suite itself runs under a launcher")
    assert distributed.current() == distributed.World()
    assert distributed.on_main(lambda: 2.0) == 2.0
