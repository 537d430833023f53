"""The scripts in examples/ run as documented (tiny budgets) and write what they say they write."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _run(command: list[str], cwd: Path, **env: str) -> str:
    environment = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}", **env}
    result = subprocess.run(command, cwd=cwd, env=environment, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return result.stdout


@pytest.mark.parametrize(("algo", "cls"), [("ppokfac", PPOKFAC), ("acktr", ACKTR), ("pposgd", PPOSGD)])
def test_drop_in_script(algo, cls, tmp_path):
    out = _run([sys.executable, str(EXAMPLES / "ppokfac_hopper.py"), "--algo", algo, "--timesteps", "2048"], tmp_path)
    assert f"{algo} trained 2048 steps on Hopper-v5" in out
    assert cls.load(tmp_path / f"{algo}_Hopper-v5.zip").num_timesteps == 2048
    assert (tmp_path / f"{algo}_Hopper-v5_vecnormalize.pkl").is_file()


def test_callbacks_script(tmp_path):
    out = _run(
        [sys.executable, str(EXAMPLES / "callbacks_hopper.py"), "--timesteps", "4096", "--eval-freq", "2048"]
        + ["--save-freq", "2048", "--log-dir", "runs"],
        tmp_path,
    )
    runs = tmp_path / "runs"
    assert "step 2048: learning rate" in out and "best mean evaluation return" in out
    assert (runs / "best" / "best_model.zip").is_file() and (runs / "eval" / "evaluations.npz").is_file()
    assert {p.name for p in (runs / "checkpoints").iterdir()} >= {"ppokfac_2048_steps.zip", "ppokfac_4096_steps.zip"}
    assert PPOKFAC.load(runs / "ppokfac_final.zip").num_timesteps == 4096


def test_zoo_command_lines(tmp_path):
    _run(["bash", str(EXAMPLES / "zoo.sh")], tmp_path, TIMESTEPS="2048", TRIALS="2", SEEDS="0")
    logs = tmp_path / "logs"
    runs = {str(p.relative_to(logs)) for p in logs.glob("*/*_*") if p.is_dir()}
    assert runs == {
        "ppokfac/Hopper-v5_1",
        "ppokfac/Hopper-v5_2",
        "ppokfac/Hopper-v5_3",  # -optimize: rl-zoo3 writes the run's config there, no model
        "ppokfac/Hopper-v5_4",
        "ppokfac/Swimmer-v5_1",
        "acktr/HalfCheetah-v5_1",
        "pposgd/HalfCheetah-v5_1",
    }
    assert PPOKFAC.load(logs / "ppokfac" / "Hopper-v5_2" / "Hopper-v5.zip").n_epochs == 4
    assert PPOKFAC.load(logs / "ppokfac" / "Hopper-v5_4" / "Hopper-v5.zip").n_steps == 4096
    assert not PPOKFAC.load(logs / "ppokfac" / "Swimmer-v5_1" / "Swimmer-v5.zip").adaptive_lr
    assert len(list((logs / "ppokfac").glob("report_Hopper-v5_2-trials-2048-*.csv"))) == 1
    assert list((tmp_path / "runs" / "Hopper-v5").glob("PPOKFAC_1/events.out.tfevents*"))


def test_distributed_script_under_torchrun(tmp_path, torchrun_lock):
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2"]
    out = _run([*command, str(EXAMPLES / "distributed_hopper.py"), "--timesteps", "2048"], tmp_path)
    assert "ppokfac trained 2048 steps on each of 2 ranks" in out
    assert PPOKFAC.load(tmp_path / "ppokfac_Hopper-v5_distributed.zip").num_timesteps == 2048
    assert (tmp_path / "ppokfac_Hopper-v5_distributed_vecnormalize.pkl").is_file()
