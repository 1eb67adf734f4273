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
