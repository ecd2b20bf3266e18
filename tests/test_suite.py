"""The task suite: each task's success test accepts the expert and rejects what a policy without
the information would do (blind, language-blind, holding still); success needs the hold."""

import copy

import numpy as np
import pytest

from lerobot_policy_neon.sim.baselines import BlindExpert, LanguageBlindExpert, StillActor
from lerobot_policy_neon.sim.env import NeonG1Env
from lerobot_policy_neon.sim.expert import ExpertActor, ScriptedExpert
from lerobot_policy_neon.sim.rollout import run_episode
from lerobot_policy_neon.sim.suites import LANGUAGE_AXES, SUITES, suite_groups, suite_tasks
from lerobot_policy_neon.sim.tasks import TASKS

SUITE = suite_tasks("g1_all")
SEEDS = (11, 12, 13)


class WrongWords:
    """The expert, seeing everything, carrying out an instruction that names something else."""

    def __init__(self, env, pick: int):
        self.expert, self.pick = ScriptedExpert(env.model, env.control_mode, 0.1), pick

    def reset(self, env):
        others = [a for a in env.task_obj.alternatives() if a != env.task_obj.slots()]
        self.task = copy.deepcopy(env.task_obj)
        self.task.choose(**others[self.pick % len(others)])
        self.expert.reset(env.data)

    def act(self, env, obs):
        self.task.check(env.model, env.data)
        return self.expert.act(env.data, self.task)


@pytest.mark.parametrize("task", SUITE)
def test_expert_passes_and_ablated_experts_fail(task):
    env = NeonG1Env(task=task, cameras=())
    expert, still = ExpertActor(env), StillActor()
    for seed in SEEDS:
        assert run_episode(env, expert, seed).success, (task, seed)
        assert not run_episode(env, still, seed).success, (task, seed)
    if TASKS[task].axis in LANGUAGE_AXES:
        for k, seed in enumerate(SEEDS):
            episode = run_episode(env, WrongWords(env, k), seed)
            assert not episode.success, (task, seed)
    else:
        blind = BlindExpert(env)
        assert sum(run_episode(env, blind, s).success for s in (*SEEDS, 14, 15)) <= 1, task


@pytest.mark.parametrize("task", [t for t in SUITE if TASKS[t].axis in LANGUAGE_AXES])
def test_language_blind_expert_succeeds_when_its_guess_is_right(task):
    """Its chance-level score comes from guessing, not from being unable to do the task."""
    env = NeonG1Env(task=task, cameras=())

    class RightGuess(LanguageBlindExpert):
        def reset(self, env):
            super().reset(env)
            self.task = copy.deepcopy(env.task_obj)

    assert run_episode(env, RightGuess(env), SEEDS[0]).success


@pytest.mark.parametrize("task", ["reach_point", "walk_and_touch"])
def test_touching_once_is_not_success_the_hold_is(task):
    """An actor that leaves as soon as its hand first reaches the marker never succeeds."""
    env = NeonG1Env(task=task, cameras=())
    expert = ExpertActor(env)

    class TouchAndLeave:
        def reset(self, env):
            expert.reset(env)
            self.left = None

        def act(self, env, obs):
            if self.left is None and env.task_obj.hold.count >= 1:
                self.left = np.concatenate([env.state()[:14] + 0.4, np.zeros(3)]).astype(np.float32)
            return expert.act(env, obs) if self.left is None else self.left

    episode = run_episode(env, TouchAndLeave(), SEEDS[0])
    assert not episode.success and episode.steps == env.task_obj.max_steps
    assert run_episode(env, expert, SEEDS[0]).success


def test_touching_a_wrong_object_fails_at_once():
    env = NeonG1Env(task="touch_object", cameras=())
    episode = run_episode(env, WrongWords(env, 0), SEEDS[0])
    assert not episode.success and episode.failure.startswith("touched ")
    assert episode.info["executed"] not in ("", env.task_obj.slots()["object"])
    assert episode.steps < env.task_obj.max_steps


def test_long_task_demos_cross_the_line_with_a_margin_and_lift_out_of_the_row():
    """The long task's demonstrations leave a clear margin past the line (a learner that pushes a
    little short still crosses; aimed at 1.5 cm they stopped 0.9-1.4 cm past), and no hand sweeps
    through the row on its way to the marker (seeds 5010, 5017, 5061 once did)."""
    from lerobot_policy_neon.sim.tasks.base import body_pos

    env = NeonG1Env(task="push_then_touch", cameras=())
    expert = ExpertActor(env)
    for seed in (5010, 5017, 5061, *SEEDS):
        assert run_episode(env, expert, seed).success, seed
        assert body_pos(env.data, env.task_obj.block)[0] - env.task_obj.line_x > 0.02, seed


def test_same_scene_other_instruction_and_language_blind_guesses():
    env = NeonG1Env(task="touch_object", cameras=())
    obs, _ = env.reset(seed=5)
    named, scene = env.task_obj.slots(), obs["agent_pos"].copy()
    other = next(a for a in env.task_obj.alternatives() if a != named)
    obs2, _ = env.reset(seed=5, options={"slots": other})
    assert env.task_obj.slots() == other and other["object"] in env.task_description
    np.testing.assert_array_equal(obs2["agent_pos"], scene)
    assert run_episode(env, ExpertActor(env), 5, options={"slots": other}).info["executed"] == other["object"]
    env.reset(seed=5, options={"instruction": "blorp the fizzle"})
    assert env.task_description == "blorp the fizzle"
    guesses = set()
    lb = LanguageBlindExpert(env, seed=0)
    for _ in range(12):
        env.reset(seed=5)
        lb.reset(env)
        guesses.add(lb.guess["object"])
    assert len(guesses) == 4  # it picks among every object the instruction could have named


def test_heldout_phrasings_are_never_training_phrasings():
    for name, cls in TASKS.items():
        if cls.axis == "classic":
            continue
        assert cls.heldout_templates and not set(cls.heldout_templates) & set(cls.templates), name
        env = NeonG1Env(task=name, cameras=(), phrasing="heldout")
        env.reset(seed=0)
        assert env.task_obj.template in cls.heldout_templates


def test_suites_group_tasks_by_axis_and_name_errors():
    assert set(SUITE) == {t for ts in SUITES.values() for t in ts}
    for suite, tasks in SUITES.items():
        assert {TASKS[t].axis for t in tasks} == {suite.removeprefix("g1_")}
    assert suite_groups("reach_point") == {"reach_point": ("reach_point",)}
    with pytest.raises(ValueError, match="g1_object"):
        suite_groups("g1_objects")


def test_env_config_builds_one_vector_env_per_task_of_a_suite():
    from lerobot_policy_neon.sim.env_config import NeonG1EnvConfig

    cfg = NeonG1EnvConfig(task="g1_all", image_size=32)
    envs = cfg.create_envs(n_envs=1)
    try:
        assert list(envs) == list(SUITES)
        assert [len(v) for v in envs.values()] == [len(t) for t in SUITES.values()]
        vec = envs["g1_object"][1]
        assert (
            vec.call("task")[0] == "push_object"
            and vec.call("_max_episode_steps")[0] == TASKS["push_object"].max_steps
        )
    finally:
        for group in envs.values():
            for vec in group.values():
                vec.close()
    single = NeonG1EnvConfig(task="reach_point").create_envs(n_envs=1)
    assert list(single) == ["neon_g1"]
    with pytest.raises(ValueError, match="--env.task='nope'"):
        NeonG1EnvConfig(task="nope")
