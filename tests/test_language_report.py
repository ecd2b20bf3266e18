"""`language_report` in the real sim with scripted actors: `chose_named` is the object the robot
engaged first, and it is defined only where every alternative names an object."""

import pytest
import torch

from lerobot_policy_neon.evaluation.language_eval import (
    language_report,
    names_objects,
    pool_training_seeds,
    wording_report,
)
from lerobot_policy_neon.sim.baselines import LanguageBlindExpert
from lerobot_policy_neon.sim.env import NeonG1Env, slot_label
from lerobot_policy_neon.sim.expert import ExpertActor

torch.set_num_threads(1)


@pytest.mark.parametrize(
    "task, objects", [("touch_object", True), ("push_then_touch", True), ("table_goal", False)]
)
def test_only_tasks_whose_alternatives_are_objects_get_a_first_choice(task, objects):
    env = NeonG1Env(task=task, image_size=64)
    env.reset(seed=5000)
    assert names_objects(env.task_obj) is objects  # table_goal can name the marker, not an object
    env.close()


def test_first_object_engaged_is_the_one_the_actor_went_for():
    env = NeonG1Env(task="push_then_touch", image_size=64)
    expert = language_report(ExpertActor(env), "push_then_touch", [5000, 5001], 64, progress=False)
    assert expert["chose_named"] == expert["success"] == 1.0
    table = expert["engaged_first"]  # each scene's named block, engaged first
    assert all(set(row) == {n} for n, row in table.items()) and sum(r[n] for n, r in table.items()) == 2
    # the language-blind expert pushes a block it guessed, perfectly: it chose the named block
    # exactly when it succeeded, and on these seeds it guessed wrong in some scenes and right in one
    seeds = list(range(5000, 5006))
    blind = language_report(LanguageBlindExpert(env, seed=0), "push_then_touch", seeds, 64, progress=False)
    assert blind["chose_named"] == blind["success"]
    assert 0 < blind["chose_named"] < 1
    table = blind["engaged_first"]  # its wrong guesses are the off-diagonal episodes
    off = sum(k for n, row in table.items() for e, k in row.items() if e != n)
    assert sum(map(sum, (row.values() for row in table.values()))) == len(seeds)
    assert off == round((1 - blind["chose_named"]) * len(seeds)) > 0
    env.close()


def test_held_out_wordings_are_tabled_by_what_was_carried_out():
    from lerobot_policy_neon.sim.tasks.goal import HELDOUT

    meaning = {w: g for g, ws in HELDOUT.items() for w in ws}
    env = NeonG1Env(task="table_goal", image_size=64)
    seeds = list(range(5000, 5006))
    expert = language_report(ExpertActor(env), "table_goal", seeds, 64, progress=False)
    table = expert["heldout_executed"]  # every unseen wording carried out as what it means
    assert set(table) <= set(meaning) and all(
        row == {meaning[w]: sum(row.values())} for w, row in table.items()
    )
    assert sum(map(sum, (row.values() for row in table.values()))) == len(seeds)
    # the language-blind expert carries out a guess: a misread wording is exactly a failed episode
    blind = language_report(LanguageBlindExpert(env, seed=0), "table_goal", seeds, 64, progress=False)
    misread = sum(
        k for w, row in blind["heldout_executed"].items() for did, k in row.items() if did != meaning[w]
    )
    assert misread == round((1 - blind["heldout_phrasing"]) * len(seeds)) > 0
    env.close()


class HeardExpert(ExpertActor):
    """The scripted expert (it carries out the scene's own goal, whatever the words), noting the
    instruction each episode showed it."""

    def __init__(self, env):
        super().__init__(env)
        self.heard = []

    def reset(self, env) -> None:
        super().reset(env)
        self.heard.append(env.task_description)


def test_a_probed_wording_replaces_the_instruction_and_is_tabled_by_what_was_carried_out():
    env = NeonG1Env(task="table_goal", image_size=64)
    seeds = list(range(5000, 5004))
    own = []
    for seed in seeds:
        env.reset(seed=seed)
        own.append(slot_label(env.task_obj.slots()))
    actor = HeardExpert(env)
    words = ["press down on the cylinder", "tap the can"]
    report = wording_report(actor, "table_goal", seeds, words, 64, progress=False)
    assert actor.heard == [w for w in words for _ in seeds]  # every scene heard the probed words
    expected = {goal: own.count(goal) for goal in own}
    assert len(expected) > 1  # the seeds' own goals differ, so the table can tell them apart
    assert report == {"wordings": {w: dict(sorted(expected.items())) for w in words}, "episodes": len(seeds)}
    env.close()


def test_cli_reports_a_checkpoint_on_held_out_scenes(tmp_path, capsys):
    import json

    from serving_helpers import save_tiny_checkpoint

    from lerobot_policy_neon.cli import main as neon

    ckpt = save_tiny_checkpoint(tmp_path / "ckpt")  # random weights: the path, not the learning
    args = ["eval", "language", f"--policy.path={ckpt}", "--task", "push_then_touch", "--episodes", "1"]
    assert neon([*args, "--image-size", "64"]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["episodes"] == 1
    assert report["chose_named"] in (0.0, 1.0) and report["follow_rate"] in (0.0, 1.0)
    assert sum(report["nonsense"].values()) == 1.0
    assert neon([*args, "--image-size", "64", "--wording", "touch the blue block"]) == 0
    probed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert list(probed["wordings"]) == ["touch the blue block"] and probed["episodes"] == 1
    assert sum(probed["wordings"]["touch the blue block"].values()) == 1


def test_cli_names_a_bad_path_or_a_task_without_alternatives(capsys):
    from lerobot_policy_neon.cli import main as neon

    with pytest.raises(FileNotFoundError, match="checkpoint /no/such/ckpt: no such folder"):
        neon(["eval", "language", "--policy.path=/no/such/ckpt", "--task", "push_then_touch"])
    with pytest.raises(SystemExit):
        neon(["eval", "language", "--policy.path=.", "--task", "reach_point"])
    assert "invalid choice: 'reach_point'" in capsys.readouterr().err


def _report(success: float, follow: float, episodes: int = 50) -> dict:
    return {
        "success": success,
        "follow_rate": follow,
        "language_blind": 0.4,
        "nonsense": {"nothing": 0.0, "the scene's own": success, "another": 1.0 - success},
        "episodes": episodes,
    }


def test_seeds_pool_into_means_each_run_and_the_interval_of_all_episodes():
    pooled = pool_training_seeds([_report(0.58, 0.4), _report(0.08, 0.12), _report(0.02, 0.04)])
    assert pooled["success"] == pytest.approx(0.68 / 3) and pooled["follow_rate"] == pytest.approx(0.56 / 3)
    assert pooled["language_blind"] == pytest.approx(0.4)  # the same scenes' baseline stays what it was
    assert pooled["success_per_seed"] == [0.58, 0.08, 0.02] and pooled["seeds"] == 3
    assert pooled["nonsense"]["another"] == pytest.approx(1 - 0.68 / 3)
    low, high = pooled["success_ci95"]  # Wilson of 34 wins in 150 episodes
    assert (low, high) == (0.167, 0.3)
    assert "engaged_first" not in pooled  # tasks that name no object have no table
    tables = [{"red": {"red": 3, "blue": 1}}, {"red": {"blue": 2}, "green": {"none": 1}}]
    both = pool_training_seeds([{**_report(0.5, 0.5), "engaged_first": t} for t in tables])
    assert both["engaged_first"] == {"green": {"none": 1}, "red": {"blue": 3, "red": 3}}
    heard = [{"tap it": {"can": 2}}, {"tap it": {"push": 1, "can": 1}}]
    both = pool_training_seeds([{**_report(0.5, 0.5), "heldout_executed": t} for t in heard])
    assert both["heldout_executed"] == {"tap it": {"can": 3, "push": 1}}
    with pytest.raises(ValueError, match=r"different scene counts: \[50, 20\]"):
        pool_training_seeds([_report(0.5, 0.5), _report(0.5, 0.5, episodes=20)])
