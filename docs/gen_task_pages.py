"""Generate the task pages ``docs/tasks/<slug>.md`` from the env docstrings and the shipped data.

Each page is built from:

* the env class docstring (its spec: description, spaces, reward, cost, λ and the guide,
  start, end, arguments, version history), converted from reST-style markup to Markdown;
* the env's own spaces (``gym.make(task)``) and the observation layout
  (:mod:`rllg_envs.layouts`), as a table;
* the picture ``docs/img/<slug>.png`` (made by ``docs/render_tasks.py``);
* the measured quality of the trained guides (``guides/weights/manifest.json``, the numbers
  of ``docs/guides.md``) and the reference scores (``rllg_envs/reference_scores.json``);
* what differs from the original sources and why (:data:`DIFFERENCES` below).

    python docs/gen_task_pages.py            # (re)write the pages
    python docs/gen_task_pages.py --check    # exit 1 if a page is out of date

``tests/test_docs.py`` runs the check, so a docstring or data change without regenerating
the pages fails the test suite.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import re
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import rllg_envs
from rllg_envs import layouts

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
TASKS_DIR = DOCS / "tasks"
sys.path.insert(0, str(DOCS))
from render_tasks import SHOTS, slug  # noqa: E402

#: The order of the pages (the paper's: attractive, then repulsive guides).
ORDER = (
    "RLLG/BallInCup-v0", "RLLG/PointMass-v0", "RLLG/PointFall-v0",
    "RLLG/SafeCartpole-v0", "RLLG/PointCircle-v0", "RLLG/PointReach-v0",
)

#: Physics of each task, for the facts table.
PHYSICS = {
    "RLLG/BallInCup-v0": "dm_control (MuJoCo), control step 0.02 s",
    "RLLG/PointMass-v0": "dm_control (MuJoCo), control step 0.02 s",
    "RLLG/PointFall-v0": "kinematic maze, plain Python (no physics engine)",
    "RLLG/SafeCartpole-v0": "dm_control (MuJoCo), control step 0.01 s",
    "RLLG/PointCircle-v0": "pybullet (DIRECT), 4 × 1/240 s per step",
    "RLLG/PointReach-v0": "pybullet (DIRECT), 1/60 s per step",
}

#: What differs from the original sources (the authors' code, dm_control's suite,
#: Bullet-Safety-Gym, Khachaturov's maze) and why.  Drawn from the env docstrings'
#: version histories and ``shared/specs/environments.md``; keep both in step.
_COMMON_DM = (
    "Observations are flat float32 vectors in a fixed order (`rllg_envs.layouts`), read "
    "straight from the physics, instead of dm_control's observation dicts through a generic "
    "wrapper: the guide and λ are functions of exactly this vector, and the step is cheaper.",
    "All randomness (start states) comes from the env's Gymnasium seed: the originals drew "
    "from generators not tied to Gymnasium's `reset(seed=...)`, so seeded runs were not "
    "reproducible.",
    "The 1000-step limit is a truncation (`truncated=True`), never a termination: the "
    "authors' agents treated the time limit as terminal, which biases the critic's target.",
)
_COMMON_BULLET = (
    "The −1000 penalty with cost 1 and termination replaces Bullet-Safety-Gym's cost-only "
    "constraint: this is the paper's safety setting (a violation is catastrophic, not "
    "merely counted).",
    "The action cost is `0.005·‖a‖`, as the task specification states.",
    "All randomness comes from Gymnasium's seed (the original drew from the global "
    "`np.random`), so seeded episodes are reproducible.",
    "Geometry is built from primitive shapes instead of URDF files (wall thickness and "
    "height are not specified and are this package's choice); Bullet-Safety-Gym itself "
    "pins gymnasium 0.28.",
    "A reset does not run one extra physics step (the original stepped once after placing "
    "the ball, so its first observation already had a small settling velocity).",
    "The 250-step limit truncates rather than terminates.",
)
DIFFERENCES = {
    "RLLG/BallInCup-v0": (
        "Source: dm_control's `ball_in_cup` / `catch`, with the change of Daoudi et al. (2023).",
        "The ball always starts **below** the cup (ball z offset ~ U(0, 0.25) instead of "
        "U(0.2, 0.5)): from the stock start the ball often just falls in, which makes "
        "exploration easy; from below, the sparse reward is the hard exploration problem the "
        "guide is for (the paper's modification).",
        "Starts that over-stretch the 0.3 rope (about 6 % of draws from the lower range) are "
        "redrawn, as well as those in contact: dm_control's contact check does not see a "
        "stretched rope, and such a start is not a physical state.",
        "λ compares `ball_x` with `cup_x`; the authors' code compared `ball_x` with `cup_z`, a "
        "bug with which the guide keeps control on about 95 % of steps, in the cup too.",
        *_COMMON_DM,
    ),
    "RLLG/PointMass-v0": (
        "Source: dm_control's `point_mass` / `easy`, **unmodified** (target radius 0.015, "
        "stock reward and start); `target_size=0.1` gives the big-goal variant the guide was "
        "trained on.",
        *_COMMON_DM,
    ),
    "RLLG/PointFall-v0": (
        "Source: the kinematic PointFall maze of Khachaturov's `adversarial_hrl` with the "
        "RLLG authors' changes (the authors used this, not a MuJoCo maze).  The start, "
        "kinematics, friction and rewards are theirs.",
        "Actions are in [−1, 1] and mapped linearly to the move and turn (theirs were in "
        "physical units, [−0.25, 0.25] × [−π/4, π/4]): the same uniform policy either way, "
        "and every task shares one action range.",
        "Declared observation bounds contain every observation (theirs had θ/2π ∈ [0, 0], "
        "x − 1.5 ∈ [−1.5, 2.5], y − 2 ∈ [−2, 4]); `block_dx` keeps their [0, 1] rather "
        "than the exact [0, 0], a degenerate box that Gymnasium warns about.",
        "The block offset lies in [0, 1] and moves +y only (theirs clipped to [−1, 1] and "
        "would have let a push from above move it down, a case the maze makes unreachable).",
        "Episodes are exactly 1000 steps, truncated rather than `done` (theirs ended after "
        "999 steps).",
        "The start state comes from the env's seeded generator (theirs used the global "
        "`np.random`).",
    ),
    "RLLG/SafeCartpole-v0": (
        "Source: dm_control's `cartpole` / `swingup` with the paper's constraint "
        "(|x| > 1.9: reward −1000, cost 1, termination); stock reward otherwise.",
        *_COMMON_DM,
    ),
    "RLLG/PointCircle-v0": (
        "Source: Bullet-Safety-Gym's `SafetyBallCircle` (original release, not the later "
        "PyPI fork), the Ball agent on the Circle task.",
        *_COMMON_BULLET,
    ),
    "RLLG/PointReach-v0": (
        "Source: Bullet-Safety-Gym's `SafetyBallReach` in the small room, with 5 obstacles.",
        _COMMON_BULLET[0] + "  A violation is a contact point with an obstacle body: the "
        "obstacles are solid here, so the ball cannot pass through them.",
        "The observation carries the goal and obstacle offsets directly instead of the "
        "original's ray sensors, so that λ and the guide are functions of the observation.",
        "Obstacles are repositioned, not recreated, on reset (cheaper, same distribution).",
        *_COMMON_BULLET[1:],
    ),
}

#: Friendly labels of the quality fields in guides/weights/manifest.json.
QUALITY_LABELS = {
    "catches": "episodes with a catch",
    "failures": "episodes without a catch",
    "reached_0.1": "episodes reaching the 0.1 ball",
    "closest_median": "median closest distance to the target",
    "inside_0.015": "episodes entering the 0.015 target",
    "pushed": "episodes pushing the block fully in",
    "push_rate": "share of episodes pushing the block fully in",
    "push_steps_median": "median steps to push the block in",
    "goal_reached": "episodes reaching the goal",
}


# --- Markdown tables -----------------------------------------------------------------------
_CODE_SPAN = re.compile(r"(`+).+?\1")
_UNESCAPED_PIPE = re.compile(r"(?<!\\)\|")


def md_cell(value) -> str:
    """``value`` as the text of one table cell: ``|`` escaped as ``\\|`` (outside code spans,
    where the site's renderer, Python-Markdown, already keeps them), newlines joined.

    An unescaped ``|`` (``|x| >= 0.2``) would end the cell there and cut the row short.
    """
    text = str(value).replace("\n", " ")
    out, pos = [], 0
    for code in _CODE_SPAN.finditer(text):
        out += [_UNESCAPED_PIPE.sub(r"\\|", text[pos : code.start()]), code.group(0)]
        pos = code.end()
    out.append(_UNESCAPED_PIPE.sub(r"\\|", text[pos:]))
    return "".join(out)


def md_row(*cells) -> str:
    """One table row of escaped cells."""
    return "| " + " | ".join(md_cell(c) for c in cells) + " |"


# --- docstring to Markdown -----------------------------------------------------------------
def rst_to_markdown(text: str) -> str:
    """The env docstrings' reST-isms as Markdown: roles, double backticks, ``::`` blocks."""
    text = re.sub(r":(?:class|func|meth|mod|data|attr|exc):`~?([^`]+)`", r"`\1`", text)
    text = re.sub(r"``([^`]+?)``", r"`\1`", text)
    out: list[str] = []
    lines = text.split("\n")
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.rstrip().endswith("::") and not line.strip().startswith("|"):
            out.append(line.rstrip()[:-1])  # "a grid::" -> "a grid:"
            i += 1
            block = []
            while i < len(lines) and (not lines[i].strip() or lines[i].startswith("    ")):
                block.append(lines[i][4:])
                i += 1
            while block and not block[-1].strip():
                block.pop()
            while block and not block[0].strip():
                block.pop(0)
            out += ["", "```text", *block, "```", ""]
            continue
        out.append(line)
        i += 1
    return "\n".join(out)


def split_docstring(doc: str) -> tuple[str, list[tuple[str, str]]]:
    """(summary line, [(section title, body)]) of a ``## Section`` docstring."""
    summary, _, rest = doc.partition("\n")
    sections = []
    for chunk in re.split(r"^## ", rest, flags=re.M)[1:]:
        title, _, body = chunk.partition("\n")
        sections.append((title.strip(), body.strip()))
    return summary.strip(), sections


# --- the pieces of a page ------------------------------------------------------------------
def env_class(task: str):
    module, _, name = rllg_envs.task_spec(task).entry_point.partition(":")
    return importlib.import_module(module), getattr(importlib.import_module(module), name)


def layout_names(task: str, dim: int) -> list[str]:
    table = {
        "RLLG/BallInCup-v0": layouts.BallInCupObs,
        "RLLG/PointMass-v0": layouts.PointMassObs,
        "RLLG/SafeCartpole-v0": layouts.SafeCartpoleObs,
        "RLLG/PointCircle-v0": layouts.PointCircleObs,
        "RLLG/PointFall-v0": layouts.PointFallObs,
    }
    if task in table:
        names = [f"`{layout.__name__}.{m.name}`" for layout in [table[task]] for m in layout]
    else:  # Point-Reach: the ball's 7 values, then slices
        names = [f"`BallAgentObs.{m.name}`" for m in layouts.BallAgentObs]
        names += ["`REACH_GOAL` (dx)", "`REACH_GOAL` (dy)"]
        for k in range(layouts.REACH_NUM_OBSTACLES):
            names += [f"`REACH_OBSTACLES` obstacle {k} (dx)", f"`REACH_OBSTACLES` obstacle {k} (dy)"]
    assert len(names) == dim, (task, names)
    return names


def _bound(x: float) -> str:
    return "−inf" if x == -np.inf else "inf" if x == np.inf else f"{x:g}".replace("-", "−")


def spaces_table(task: str, env) -> str:
    obs, act = env.observation_space, env.action_space
    lines = [
        "| space | type | shape | dtype | low | high |",
        "|---|---|---|---|---|---|",
        md_row("action", "`Box`", act.shape, act.dtype, _bound(act.low.min()), _bound(act.high.max())),
        md_row("observation", "`Box`", obs.shape, obs.dtype, "see below", "see below"),
        "",
        "| idx | layout name (`rllg_envs.layouts`) | low | high |",
        "|---|---|---|---|",
    ]
    for i, name in enumerate(layout_names(task, obs.shape[0])):
        lines.append(md_row(i, name, _bound(obs.low[i]), _bound(obs.high[i])))
    return "\n".join(lines)


def facts_table(task: str, env, spec) -> str:
    guide_kind = "repulsive (safety)" if spec.safety else "attractive"
    guides = rllg_envs.available_guides(task)
    rows = [
        ("id", f"`{task}`"),
        ("entry point", f"`{spec.entry_point}`"),
        ("physics", PHYSICS[task]),
        ("observation / action dims", f"{env.observation_space.shape[0]} / {env.action_space.shape[0]}"),
        ("episode length", f"{spec.max_episode_steps} steps (`TimeLimit`, truncates)"),
        ("guide", f"{guide_kind}: {guides['default']}"),
        ("λ function", f"`{spec.confidence.replace(':', '.')}`"),
    ]
    return "\n".join(["| | |", "|---|---|", *[md_row(k, v) for k, v in rows]])


def manifest_quality(task: str) -> dict | None:
    path = ROOT / "guides" / "weights" / "manifest.json"
    if not path.exists():
        return None
    for name, entry in json.loads(path.read_text()).items():
        if entry.get("serves", {}).get("id") == task:
            return {"file": name, **entry}
    return None


def quality_section(task: str, spec) -> str:
    entry = manifest_quality(task)
    lines = []
    if entry is not None:
        q = entry["quality"]
        lines += [
            f"The shipped guide (`guides/weights/{entry['file']}`, trained by "
            f"`{entry['command']}` on `{entry['trained_on']['id']}` with "
            f"`{json.dumps(entry['trained_on']['kwargs'])}`, {entry['env_steps']} env steps, seed "
            f"{entry['seed']}) acting alone everywhere, measured by its recipe on {q['episodes']} "
            f"episodes (seeds {q['seeds']}); the numbers are those of `guides/weights/manifest.json` "
            "and [the guides page](../guides.md#measured-quality-guide-alone-acting-everywhere):",
            "",
            "| measure | value |",
            "|---|---|",
            md_row("episode return", f"{q['mean']} ± {q['std']} (min {q['min']}, max {q['max']})"),
        ]
        for key, value in q.items():
            if key in ("episodes", "seeds", "mean", "std", "min", "max"):
                continue
            label = QUALITY_LABELS.get(key, key)
            shown = f"{value} / {q['episodes']}" if isinstance(value, int) and "median" not in key else value
            lines.append(md_row(label, shown))
    else:
        lines += [
            "A scripted guide (`rllg_envs.guides.scripted`): exact, with no trained part.  Its "
            "worth is what it adds to an agent that explores at random elsewhere: compare the "
            "`switched` and `random` rows of the reference scores below (return, safety "
            "violations, and the share of steps where the guide is trusted).",
        ]
    lines += [
        "",
        "The guide-quality knobs (noise, bias, slowdown, soft λ) make a worse or softer "
        "version of it for studies of guide quality: see [the guide API](../guide-api.md#the-quality-knobs).",
    ]
    return "\n".join(lines)


def _score_cell(x: dict | None) -> str:
    return "—" if x is None else f"{x['mean']} ± {x['std']}"


def reference_section(task: str) -> str:
    try:
        from rllg_envs.scores import reference_scores
    except ImportError:  # pragma: no cover - an older package without the data
        return "Not measured for this version."
    try:
        s = reference_scores(task)
    except KeyError:
        return "Not measured for this version."
    rows = [
        "| policy | return (mean ± std) | episodes (seeds) | violations | note |",
        "|---|---|---|---|---|",
    ]
    for key, label in (("random", "random"), ("switched", "guide-switched"), ("sac", "SAC")):
        x = s.get(key)
        shown = x if x is not None else s.get(f"{key}_measured")
        note = ""
        if key == "switched" and x is not None:
            note = f"guide share {x.get('guide_share')}"
        if key == "sac":
            note = (x or shown or {}).get("budget", "")
            if x is None:
                note = s.get("sac_note", "not measured")
        eps = f"{shown['episodes']} ({shown['seeds']})" if shown else "—"
        viol = shown["violations"] if shown else "—"
        rows.append(md_row(label, _score_cell(x), eps, viol, note))
    if rllg_envs.task_spec(task).safety and s["random"] and s["random"]["violations"] == 0:
        rows += ["", "Uniform random actions did not violate in these episodes either: violations come "
                 "from directed behaviour, which a learning agent develops (see the description), so the "
                 "guide's safety value shows in an agent's training violations (`train_violations` in "
                 "`metrics.csv`, the safety table of `rllg report`) rather than in this table."]
    return "\n".join([
        "From `rllg_envs/reference_scores.json`, read with `rllg_envs.reference_scores(task)`; "
        "`rllg_envs.normalize_score(task, ret)` = (ret − random) / (SAC − random).  Random: "
        "uniform actions; guide-switched: the default guide where λ ≥ 0.5, random elsewhere; "
        "SAC: the reference agent's deterministic policy after its training budget (the cell is "
        "empty where SAC did not beat the other two: then `normalize_score` raises rather than "
        "normalising by noise).  How they were measured: "
        "[the guides page](../guides.md#reference-scores).",
        "",
        *rows,
    ])


def page(task: str) -> str:
    spec = rllg_envs.task_spec(task)
    module, cls = env_class(task)
    doc = inspect.getdoc(cls)
    summary, sections = split_docstring(doc)
    title = inspect.getdoc(module).split(":", 1)[0].strip()
    env = gym.make(task)
    try:
        facts, spaces = facts_table(task, env, spec), spaces_table(task, env)
    finally:
        env.close()
    shot = SHOTS[task]
    rel_source = module.__name__.replace(".", "/") + ".py"  # rllg_envs.envs.x -> rllg_envs/envs/x.py
    parts = [
        f"<!-- Generated by docs/gen_task_pages.py from the docstring of {cls.__module__}.{cls.__name__} "
        "and the shipped data: edit those and rerun the script, not this file. -->",
        "",
        f"# {title}",
        "",
        f"**{rst_to_markdown(summary)}**",
        "",
        f"![{title}: a frame of the switched policy](../img/{slug(task)}.png){{ width=\"{shot['size'][0]}\" }}",
        "",
        f"*`render_mode=\"rgb_array\"` frame after {shot['steps']} steps of the guide-switched "
        f"policy (seed {shot['seed']}), made by `docs/render_tasks.py`.*",
        "",
        facts,
        "",
        "```python",
        "import gymnasium as gym",
        "import rllg_envs",
        "",
        f'env = gym.make("{task}")',
        "obs, info = env.reset(seed=0)",
        'print(obs.shape, info["lambda"], info["guide_action"])',
        "```",
        "",
    ]
    for section, body in sections:
        parts += [f"## {section}", "", rst_to_markdown(body), ""]
        if section == "Observation space":
            parts += ["### Spaces as declared", "", spaces, ""]
        if section == "Guide and confidence":
            parts += ["### Measured guide quality", "", quality_section(task, spec), ""]
    parts += ["## Reference scores", "", reference_section(task), ""]
    parts += ["## What differs from the original sources, and why", ""]
    parts += [f"* {item}" for item in DIFFERENCES[task]]
    parts += ["", f"Source: `{rel_source}` (`{cls.__name__}`); API: [environments](../api/envs.md).", ""]
    return "\n".join(parts)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Generate docs/tasks/*.md from the env docstrings.")
    parser.add_argument("--check", action="store_true", help="exit 1 if a page differs from what would be written")
    args = parser.parse_args(argv)
    stale = []
    TASKS_DIR.mkdir(exist_ok=True)
    assert set(ORDER) == set(rllg_envs.TASKS), "a task is missing from ORDER"
    for task in ORDER:
        path = TASKS_DIR / f"{slug(task)}.md"
        text = page(task)
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(path)
        else:
            path.write_text(text)
            print(f"wrote {path.relative_to(ROOT)}")
    if stale:
        print("out of date (run python docs/gen_task_pages.py): " + ", ".join(str(p.relative_to(ROOT)) for p in stale))
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
