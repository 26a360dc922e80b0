"""scripts/gpu_check.py end to end on the CPU at toy size (--device cpu --tiny), so that the first GPU lent to the
project is not lost to a bug in the script."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from tests.scripts import ROOT


def test_gpu_check_runs_end_to_end_on_the_cpu_at_toy_size(tiny_dataset_root, tmp_path):
    """Every stage of the GPU run at toy size: the speed table's three modes (the compiled one, MAE-ACT's row's,
    through dynamo's graph capture), both rows trained and evaluated, and lockstep at G = 1 and at a G with a
    padded group."""
    out = tmp_path / "check"
    cmd = [sys.executable, "-m", "scripts.gpu_check", "--device", "cpu", "--tiny", "--workers", "1",
           "--data-root", str(tiny_dataset_root), "--out", str(out)]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "| act_separate_transfer_cube | bf16 |" in done.stdout and "lockstep G = 4:" in done.stdout
    assert "| mae_act_ukh | bf16 + compile |" in done.stdout  # at toy size one row compiles (the graph capture)
    report = json.loads((out / "gpu_check.json").read_text())
    assert report["tiny"] is True and set(report["rows"]) == {"act_separate_transfer_cube", "mae_act_ukh"}
    assert set(report["lockstep_episodes_per_min"]) == {"1", "4"}
    assert all(rate > 0 for rate in report["lockstep_episodes_per_min"].values())
    speed = json.loads((out / "speed.json").read_text())
    assert speed["compile_backend"] == "eager"
    assert {"mae_act_ukh fp32", "mae_act_ukh bf16", "mae_act_ukh bf16 + compile"} <= set(speed["rows"])
    assert (
        speed["rows"]["mae_act_ukh bf16"]["vs_eager"] == 1.0
        and speed["rows"]["mae_act_ukh bf16 + compile"]["vs_eager"] > 0
    )
    lockstep = json.loads((out / "lockstep_g4" / "eval.json").read_text())
    assert lockstep["protocol"]["group"] == 4 and len(lockstep["episodes"]) == 6
