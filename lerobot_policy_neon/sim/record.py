"""Roll the scripted expert in the sim and write a LeRobot v3 dataset (video, state, action, task).

Feature keys match what `lerobot-eval --env.type=neon_g1` feeds a policy, and the state/action
names follow LeRobot's unitree_g1 keys, so the same training command works on sim and real data.
`record_suite` (`neon sim record`) records every task of a suite into one multi-task dataset,
resumable and in parallel (it runs on the synthetic-data generator with no scene variations).
"""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from .dataset_features import dataset_features, sim_video_encoder


def record_expert(
    root: str | Path,
    task: str,
    n_episodes: int,
    *,
    control_mode: str = "arms_only",
    image_size: int = 128,
    fps: int = 10,
    seed: int = 0,
    repo_id: str | None = None,
    eef_state: bool = False,
    lidar: bool = False,
    only_successes: bool = True,
    progress: bool = True,
) -> dict:
    """Record `n_episodes` expert episodes (seeds seed, seed+1, ...); failed ones are skipped
    (and reported) unless only_successes is False. Returns counts."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from .env import NeonG1Env
    from .expert import ExpertActor
    from .rollout import run_episode

    env = NeonG1Env(
        task=task, control_mode=control_mode, fps=fps, image_size=image_size, eef_state=eef_state, lidar=lidar
    )
    expert = ExpertActor(env)
    ds = LeRobotDataset.create(
        repo_id=repo_id or f"neon/sim_{task}",
        fps=fps,
        root=root,
        robot_type="unitree_g1",
        features=dataset_features(
            control_mode, image_size, env.cameras, eef_state, env.lidar.n if lidar else 0
        ),
        use_videos=True,
        rgb_encoder=sim_video_encoder(),
    )
    kept = failed = 0
    seed_i = seed
    bar = tqdm(total=n_episodes, desc=f"recording {task}", disable=not progress)
    while kept < n_episodes:
        episode = run_episode(env, expert, seed_i, record=True)
        seed_i += 1
        if episode.success or not only_successes:
            for f in episode.frames:
                ds.add_frame(f)
            ds.save_episode()
            kept += 1
            bar.update(1)
        else:
            failed += 1
            if failed > n_episodes:
                raise RuntimeError(
                    f"the expert failed {failed} episodes of {task!r}; the task setup is broken"
                )
    bar.close()
    ds.finalize()
    env.close()
    return {"episodes": kept, "expert_failures_skipped": failed, "frames": ds.num_frames}


def record_suite(
    suite: str,
    episodes_per_task: int,
    out: str | Path,
    *,
    image_size: int = 128,
    fps: int = 10,
    seed: int = 0,
    workers: int = 1,
    control_mode: str = "arms_only",
    repo_id: str | None = None,
    progress: bool = True,
    every_instruction: bool = False,
    settle_steps: int | None = None,
) -> dict:
    """One multi-task LeRobot dataset with `episodes_per_task` expert episodes of every task of
    `suite` (a suite name, g1_all, or one task); instructions in the tasks' training phrasings,
    `meta/provenance.jsonl` says per episode which task, seed, phrasing and meaning. An interrupted
    run resumes with the parts it has. `every_instruction`: each scene once per thing its instruction
    could name (the episodes of a scene then differ only in the words). `settle_steps`: steps recorded
    after each success, the expert holding its last targets (default: the generator's, 3)."""
    from ..synth.generate import generate
    from ..synth.spec import SynthSpec, TaskSpec
    from .suites import suite_tasks

    spec = SynthSpec(
        name=suite,
        tasks=[TaskSpec(t, episodes_per_task) for t in suite_tasks(suite)],
        seed=seed,
        control_mode=control_mode,
        fps=fps,
        image_size=image_size,
        every_instruction=every_instruction,
        **({} if settle_steps is None else {"settle_steps": settle_steps}),
    )
    return generate(
        spec, out, workers=workers, progress=progress, repo_id=repo_id or f"neon/{suite.replace(',', '_')}"
    )
