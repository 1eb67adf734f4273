"""The guide recipes and the reference-score script, run end to end at a tiny budget.

They train the reference SAC, so a change of the trainer's interface breaks them; here
they run for real (eager, 2 epochs) without touching the shipped weights or scores.
"""

import json
import runpy
from pathlib import Path

import pytest

pytest.importorskip("torch")

from rllg_envs.baselines import recipes  # noqa: E402
from rllg_envs.guides.trained import MANIFEST, WEIGHTS_DIR, sha256_of  # noqa: E402
from rllg_envs.scores import REFERENCE_SCORES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", sorted(recipes.RECIPES))
def test_recipe_runs_at_a_tiny_budget_and_writes_nothing_shipped(name, tmp_path, capsys):
    shipped = {p: sha256_of(p) for p in (MANIFEST, WEIGHTS_DIR / f"{name}.npz")}
    out = tmp_path / name
    try:
        recipes.main([name, "--epochs", "2", "--out", str(out), "--no-compile"])
    except SystemExit as stop:  # a 2-epoch actor may well be outside the quality band
        assert "no snapshot satisfies the rule" in str(stop) or "outside the band" in str(stop), stop
    assert (out / "metrics.csv").read_text().count("\n") == 3  # header + 2 epochs
    scores = json.loads((out / "selection.json").read_text())
    assert list(scores) == ["2"] and scores["2"], scores  # the one snapshot, scored as a guide
    assert {p: sha256_of(p) for p in shipped} == shipped  # --epochs below the recipe's never writes
    assert "wrote" not in capsys.readouterr().out


def test_recipe_rejects_a_bad_budget(tmp_path):
    with pytest.raises(SystemExit) as stop:
        recipes.main(["point_mass", "--epochs", "0", "--out", str(tmp_path / "x")])
    assert stop.value.code == 2


def test_reference_score_script_at_a_tiny_budget(tmp_path):
    shipped = sha256_of(REFERENCE_SCORES)
    scores = tmp_path / "scores.json"
    scores.write_text(REFERENCE_SCORES.read_text())
    script = runpy.run_path(str(ROOT / "benchmarks" / "reference_scores.py"))
    script["sac"].__globals__["EPISODES"] = 2  # scored on 2 episodes instead of 20
    script["main"](["--scores", str(scores), "--no-compile", "sac", "RLLG/SafeCartpole-v0", "1"])
    row = json.loads(scores.read_text())["tasks"]["RLLG/SafeCartpole-v0"]
    assert row["sac_measured"]["budget"] == "SAC after 1k env steps, seed 0"
    assert row["sac_measured"]["episodes"] == 2
    assert sha256_of(REFERENCE_SCORES) == shipped


def test_reference_score_script_scores_a_finished_run(tmp_path):
    """sac-from-run scores the last checkpoint's policy of an rllg train run, without training."""
    import gymnasium as gym
    import numpy as np

    from rllg_envs.baselines.trainer import TrainConfig, Trainer
    from rllg_envs.episodes import run_episodes

    task, run = "RLLG/SafeCartpole-v0", tmp_path / "run"
    trainer = Trainer(TrainConfig(agent="sac", env=task, epochs=1, steps_per_epoch=200, start_steps=100,
                                  eval_episodes=1, out=str(run), compile=False, progress=False))
    trainer.run()
    env = gym.make(task, guide=None)
    zeros = np.zeros((1, 1), np.float32)
    expected = run_episodes([env], lambda obs, infos, steps: trainer.agent.act_batch(
        obs, zeros, zeros[:, 0], deterministic=True)[0], [0])[0].ret  # the script's first episode seed
    trainer.close()
    scores = tmp_path / "scores.json"
    scores.write_text(REFERENCE_SCORES.read_text())
    script = runpy.run_path(str(ROOT / "benchmarks" / "reference_scores.py"))
    script["sac"].__globals__["EPISODES"] = 1
    script["main"](["--scores", str(scores), "sac-from-run", task, str(run)])
    measured = json.loads(scores.read_text())["tasks"][task]["sac_measured"]
    assert measured["run"] == str(run) and measured["budget"].startswith("SAC after 200 env steps (1 epochs)")
    assert measured["episodes"] == 1 and measured["mean"] == pytest.approx(expected, rel=1e-3, abs=1e-2)
    with pytest.raises(SystemExit, match="a run of sac on RLLG/SafeCartpole-v0, not of sac on RLLG/PointMass-v0"):
        script["main"](["--scores", str(scores), "sac-from-run", "RLLG/PointMass-v0", str(run)])
