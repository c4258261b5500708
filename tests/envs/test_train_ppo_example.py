"""Smoke test of examples/train_ppo.py: a tiny PPO budget runs end to end and writes its model,
learning curve and evaluation against the SMC baseline. Needs the optional extra ``rl``
(stable-baselines3 + a CPU torch, docs/gym.md); skipped with that reason otherwise."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("gymnasium", reason="the example needs gymnasium (extra 'gym')")
pytest.importorskip("stable_baselines3",
                    reason="examples/train_ppo.py needs stable-baselines3 and torch (extra 'rl'; CPU torch: "
                           "docs/gym.md)")

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "train_ppo.py"


def _run(args, tmp_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, str(EXAMPLE), *args], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)


def test_train_ppo_example_tiny_budget(tmp_path):
    out = tmp_path / "ppo"
    p = _run(["--total-timesteps", "256", "--n-envs", "4", "--n-steps", "64", "--seed", "3", "--eval-episodes", "2",
              "--out-dir", str(out)], tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    for name in ("model.zip", "vecnormalize.pkl", "learning_curve.csv", "eval.csv", "summary.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name

    summary = json.loads((out / "summary.json").read_text())
    assert summary["trained_steps"] >= 256
    assert summary["train_steps_per_s"] > 0
    rows = list(csv.DictReader((out / "eval.csv").open()))
    by = {}
    for r in rows:
        by.setdefault(r["policy"], []).append(r)
    assert set(by) == {"ppo", "ppo_stochastic", "smc"}
    for name, rs in by.items():
        assert [int(r["seed"]) for r in rs] == [10_000, 10_001], name
        assert all(1 <= int(r["steps"]) <= 1000 for r in rs)
        assert all(1 <= int(r["failed_rotor"]) <= 8 and 1.0 <= float(r["onset_s"]) <= 5.0 for r in rs)
        s = summary[name]
        assert s["episodes"] == 2 and 0.0 <= s["crash_rate"] <= 1.0
    # same reset seeds -> the same fault for every policy
    for k in range(2):
        assert len({(by[n][k]["failed_rotor"], by[n][k]["onset_s"]) for n in by}) == 1
    # the baseline holds the hover with one failed rotor (docs/gym.md): no crash, cm-level RMS
    assert summary["smc"]["crash_rate"] == 0.0
    assert summary["smc"]["mean_position_rms_m"] < 0.1

    # the saved model loads and acts in the env's action space
    from stable_baselines3 import PPO

    model = PPO.load(out / "model.zip", device="cpu")
    assert model.action_space.shape == (8,)

    # --load evaluates that model again without training: same deterministic episodes
    again = tmp_path / "again"
    p = _run(["--load", str(out), "--eval-episodes", "2", "--out-dir", str(again)], tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    assert not (again / "model.zip").exists()
    rows2 = list(csv.DictReader((again / "eval.csv").open()))
    det = [r for r in rows if r["policy"] in ("ppo", "smc")]
    det2 = [r for r in rows2 if r["policy"] in ("ppo", "smc")]
    assert det == det2


@pytest.mark.parametrize("args, needle", [
    (["--n-envs", "0"], "--n-envs = 0"),
    (["--total-timesteps", "many"], "--total-timesteps = 'many'"),
    (["--reward-weight", "alive"], "--reward-weight = 'alive'"),
    (["--reward-weight", "speed=1"], "reward_weights.speed"),
    (["--load", "no-such-dir"], "--load = 'no-such-dir': no model.zip"),
])
def test_train_ppo_example_bad_options_exit_2(args, needle, tmp_path):
    p = _run([*args, "--out-dir", str(tmp_path / "x")], tmp_path)
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert needle in p.stderr
