"""`language_report` in the real sim with scripted actors: `chose_named` is the object the robot
engaged first, and it is defined only where every alternative names an object."""

import pytest
import torch

from lerobot_policy_neon.evaluation.language_eval import language_report, names_objects
from lerobot_policy_neon.sim.baselines import LanguageBlindExpert
from lerobot_policy_neon.sim.env import NeonG1Env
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
    # the language-blind expert pushes a block it guessed, perfectly: it chose the named block
    # exactly when it succeeded, and on these seeds it guessed wrong in some scenes and right in one
    seeds = list(range(5000, 5006))
    blind = language_report(LanguageBlindExpert(env, seed=0), "push_then_touch", seeds, 64, progress=False)
    assert blind["chose_named"] == blind["success"]
    assert 0 < blind["chose_named"] < 1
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
