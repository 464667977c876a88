"""Minari datasets of ``PMETPush-v0``: ``pmet collect`` records an agent's evaluation trials with
``minari.DataCollector``; :func:`replay_episode` reproduces an episode exactly; :func:`train_bc`
fits a behaviour-cloning policy to a dataset.

Needs the ``minari`` extra (``pip install "pmet[minari]"``; :func:`train_bc` also the ``rl``
extra); ``import pmet`` never imports Minari.

**What an episode is.** One iteration of the paper's protocol, exactly as
:func:`pmet.evaluation.evaluate` runs it: trial ``t`` starts from the seeded reset
``seed * 10007 + t`` (the episode's Minari ``seed``), its later iterations from unseeded resets
that continue the trial (same table, the object where the last push left it; Minari's
``minari_autoseed=False``). Each step stores the observation, the action, the reward, the
termination and truncation, and the infos of :data:`INFO_KEYS`, the ground truth among them
(``true_pose``, ``true_max_error``, ``is_success``; for scoring and analysis, never an agent's
input). Episode metadata adds ``trial``, ``trial_seed`` and ``iteration``.

**Exact replay.** pmet is deterministic per seed, so an episode is reproduced bit for bit by
replaying, in a fresh env, the recorded actions of its trial from the trial's seeded reset, the
unseeded resets between the iterations included (:func:`replay_episode`; ``tests/test_minari.py``
compares every observation). No state snapshot is stored.

**Metadata.** Minari's own (``algorithm_name``, ``code_permalink``, ``requirements``,
``ref_min_score``: random's mean episode return, ``ref_max_score``: the manipulation map's,
both from :func:`pmet.evaluation.evaluate` on reference trials the dataset does not hold) and
``pmet`` (version, agent, scenario, protocol, seeds and trial seeds, the reference evaluations'
protocol and summaries, how to replay).
"""

from __future__ import annotations

import os
import re
import subprocess
import warnings
from typing import Any, Dict, List, Optional

import gymnasium as gym
import numpy as np

from pmet._core import DEFAULT_MAX_PUSHES
from pmet._core import __version__ as pmet_version
from pmet._schema import TRIAL_STRIDE
from pmet.errors import InvalidArgumentError
from pmet.learn.bc import episode_meta, require_minari

INFO_KEYS = (
    "is_success",
    "pushes",
    "true_max_error",
    "estimate_error",
    "estimated_rms_error",
    "true_pose",
    "estimated_pose",
    "goal",
    "robot_time",
    "trial",
    "iteration",
)
"""The info fields stored at every step (and at each reset): the env's estimates, the robot's
records and the ground truth (``true_pose``, ``true_max_error``, ``is_success``,
``estimate_error``). The acquired model (``info["model"]``, at a trial's start only) and the
push's details are left out: Minari needs the same fields at every step."""


DATA_FORMATS = ("hdf5", "arrow")
"""Minari's storage formats: HDF5 (its default) and Apache Arrow."""


def reference_seed(seed: int) -> int:
    """The evaluation seed of the reference scores of a dataset collected with ``seed``:
    ``seed + 1``, whose trial seeds (``(seed + 1) * 10007 + t``) no dataset of up to 10007
    trials holds."""
    return int(seed) + 1


def _step_data_callback():
    from minari import StepDataCallback

    class PMETStepData(StepDataCallback):
        """Keeps the infos of :data:`INFO_KEYS`, in plain numeric types."""

        def __call__(self, env, obs, info, action=None, rew=None, terminated=None, truncated=None):
            step = super().__call__(env, obs, info, action, rew, terminated, truncated)
            kept = {}
            for k in INFO_KEYS:
                v = info[k]
                kept[k] = np.asarray(v, dtype=np.float64) if isinstance(v, np.ndarray) else v
            step["info"] = kept
            return step

    return PMETStepData


def _code_version() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        commit = subprocess.run(
            ["git", "-C", here, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"pmet {pmet_version}" + (f", git {commit}" if commit else "")


def _check_dataset_id(dataset_id: str) -> None:
    minari = require_minari()
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.storage.datasets_root_dir import get_dataset_path

    if not isinstance(dataset_id, str):
        raise InvalidArgumentError(f"invalid argument `dataset` = {dataset_id!r}: must be a string")
    try:
        parse_dataset_id(dataset_id)
        ok = re.search(r"-v\d+$", dataset_id) is not None
    except (ValueError, TypeError):
        ok = False
    if not ok:
        raise InvalidArgumentError(
            f"invalid argument `dataset` = {dataset_id!r}: a Minari ID is (namespace/)name-vN, e.g. pmet/peanut-mm-v0"
        ) from None
    path = get_dataset_path(dataset_id)
    if os.path.exists(path):
        raise InvalidArgumentError(
            f"invalid argument `dataset` = {dataset_id!r}: a dataset with this ID exists at {path} "
            f"(minari delete {dataset_id}, or another version)"
        )
    del minari


def sparse_mean_return(doc: Dict[str, Any]) -> float:
    """The mean episode return of a results document's iterations under the sparse reward
    (version 2) with the failure penalty: +1 for a success, 0 for a truncation, −1 for a
    failure."""
    value = {"success": 1.0, "failure": -1.0}
    returns = [value.get(i["outcome"], 0.0) for r in doc["runs"] for i in r["iterations"]]
    return float(np.mean(returns))


def _check_collect_args(dataset_id, trials, iterations, seed, max_pushes, reference_trials, data_format) -> None:
    """Refuse, before anything runs, a protocol argument, reference count, format or dataset ID
    that :func:`collect` cannot use."""
    from pmet.evaluation.protocol import check_protocol

    check_protocol(trials, iterations, seed, max_pushes)
    if (
        isinstance(reference_trials, bool)
        or not isinstance(reference_trials, (int, np.integer))
        or reference_trials < 0
    ):
        raise InvalidArgumentError(f"invalid argument `reference_trials` = {reference_trials!r}: must be an int >= 0")
    if trials > TRIAL_STRIDE:
        raise InvalidArgumentError(
            f"invalid argument `trials` = {trials}: at most {TRIAL_STRIDE}, so that no trial seed is a reference trial's"
        )
    if data_format not in DATA_FORMATS:
        raise InvalidArgumentError(f"invalid argument `data_format` = {data_format!r}: must be one of {DATA_FORMATS}")
    _check_dataset_id(dataset_id)


def _record_trials(collector, agent, scenario, trials, iterations, seed, max_pushes, action_mode, bar):
    """Run the evaluation trials in the Minari ``collector``; returns each episode's metadata."""
    from pmet.evaluation.protocol import trial_seed
    from pmet.evaluation.runner import run_trial

    episodes: List[Dict[str, Any]] = []
    for t in range(trials):
        run, _ = run_trial(
            agent,
            scenario,
            iterations,
            max_pushes,
            action_mode,
            t,
            seed,
            on_iteration=bar.update if bar is not None else None,
            env=collector,
            reset_options={"minari_autoseed": False},
        )
        episodes += [
            {"trial": t + 1, "trial_seed": trial_seed(seed, t), "iteration": i["iteration"]} for i in run["iterations"]
        ]
    return episodes


def _reference_summaries(scenario, reference_trials, iterations, seed, max_pushes, action_mode, progress):
    """Random's and the map's summaries at :func:`reference_seed` (none for 0 trials)."""
    from pmet.evaluation.runner import evaluate

    refs: Dict[str, Any] = {}
    if reference_trials:
        for name in ("random", "manipulation_map"):
            r = evaluate(
                name,
                scenario,
                reference_trials,
                iterations,
                reference_seed(seed),
                max_pushes,
                action_mode,
                progress=progress,
            )
            s = r["summary"]
            refs[name] = {
                "mean_return": sparse_mean_return(r),
                "pushes_to_goal": s["pushes_to_goal"],
                "pushes_to_goal_ci95": s["pushes_to_goal_ci95"],
                "success_rate": s["success_rate"],
                "reached_mm": {str(x["tolerance_mm"]): x["success_rate"] for x in s["ladder"]["rungs"]},
            }
    return refs


def _dataset_meta(label, scenario, trials, iterations, seed, max_pushes, action_mode, reference_trials, refs):
    """The ``pmet`` metadata of a collected dataset."""
    from pmet.evaluation.protocol import trial_seed

    return {
        "pmet_version": pmet_version,
        "code": _code_version(),
        "agent": label,
        "scenario": scenario,
        "trials": trials,
        "iterations": iterations,
        "seed": seed,
        "trial_seeds": [trial_seed(seed, t) for t in range(trials)],
        "max_pushes": max_pushes,
        "action_mode": action_mode,
        "episode": "one iteration: trial t starts at the seeded reset seed*10007 + t, its later iterations at "
        "unseeded resets that continue the trial",
        "replay": "pmet.scale.minari.replay_episode: the trial's actions from its seeded reset, bit-identical",
        "info_keys": list(INFO_KEYS),
        "reference": {
            "seed": reference_seed(seed),
            "trials": reference_trials,
            "iterations": iterations,
            "score": "mean episode return (sparse reward with the failure penalty: minus the pushes of a "
            "success, -max_pushes for a truncation, -max_pushes - 1 for a failure)",
            "summaries": refs,
        },
    }


def _reference_scores(env, refs, reference_trials: int, iterations: int) -> Dict[str, Any]:
    """Minari's reference scores from the summaries (none without reference trials)."""
    scores = {}
    if reference_trials:
        # the sparse reward: +1 at success, -1 at failure
        env_kwargs = env.spec.kwargs if env.spec is not None else {}
        if env_kwargs.get("reward_mode", "sparse") != "sparse":  # pragma: no cover - collect makes it sparse
            raise InvalidArgumentError("reference scores assume the sparse reward")
        scores = {
            "ref_min_score": refs["random"]["mean_return"],
            "ref_max_score": refs["manipulation_map"]["mean_return"],
            "num_episodes_average_score": reference_trials * iterations,
        }
    return scores


def collect(
    dataset_id: str,
    agent: Any = "manipulation_map",
    scenario: str = "peanut",
    trials: int = 10,
    iterations: int = 10,
    seed: int = 0,
    max_pushes: int = DEFAULT_MAX_PUSHES,
    action_mode: str = "continuous",
    reference_trials: int = 10,
    author: Optional[str] = None,
    progress: bool = True,
    data_format: str = "hdf5",
):
    """Record ``trials`` × ``iterations`` of ``agent`` on ``scenario`` (the protocol of
    :func:`pmet.evaluation.evaluate`, the same trial seeds) as the Minari dataset ``dataset_id``
    (in ``$MINARI_DATASETS_PATH``, default ``~/.minari/datasets``), with reference scores from
    ``reference_trials`` × ``iterations`` of random and of the manipulation map at
    :func:`reference_seed` (0: none), stored in Minari's ``data_format`` (``"hdf5"``, Minari's
    default, or ``"arrow"``, a few times smaller). Returns the ``MinariDataset``. The ID must be
    new: an existing dataset is never overwritten."""
    minari = require_minari()
    from pmet.agents.registry import agent_label
    from pmet.evaluation.runner import load_agent

    _check_collect_args(dataset_id, trials, iterations, seed, max_pushes, reference_trials, data_format)
    agent_spec = load_agent(agent)  # sealed, as pmet eval runs it, where it is named by a string
    env = gym.make(
        "PMETPush-v0", scenario=scenario, action_mode=action_mode, max_pushes=max_pushes, max_episode_steps=max_pushes
    )
    collector = minari.DataCollector(
        env, step_data_callback=_step_data_callback(), record_infos=True, data_format=data_format
    )
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=trials * iterations, desc=f"collecting {agent_label(agent)}", unit="iter", leave=False)
    try:
        episodes = _record_trials(
            collector, agent_spec, scenario, trials, iterations, seed, max_pushes, action_mode, bar
        )
        refs = _reference_summaries(scenario, reference_trials, iterations, seed, max_pushes, action_mode, progress)
        label = agent_label(agent)
        meta = _dataset_meta(label, scenario, trials, iterations, seed, max_pushes, action_mode, reference_trials, refs)
        scores = _reference_scores(env, refs, reference_trials, iterations)
        with warnings.catch_warnings():
            # author, e-mail and eval_env are optional; Minari warns of each
            warnings.filterwarnings("ignore", message=r"`(author|author_email|eval_env)` is set to None")
            dataset = collector.create_dataset(
                dataset_id=dataset_id,
                algorithm_name=label,
                author=author,
                code_permalink=meta["code"],
                description=(
                    f"{label} on PMETPush-v0 ({scenario}, {action_mode} actions): {trials} trials x {iterations} "
                    f"iterations of the paper's protocol, trial seeds {seed}*10007 + t; one episode per iteration"
                ),
                requirements=[f"pmet=={pmet_version}"],
                **scores,
            )
        dataset.storage.update_metadata({"pmet": meta})
        dataset.storage.update_episode_metadata(episodes, range(len(episodes)))
    finally:
        if bar is not None:
            bar.close()
        collector.close()
        agent_spec.close()
    return dataset


def trial_episodes(dataset, index: int) -> List[int]:
    """The indices of the episodes from the start of the trial of episode ``index`` up to it."""
    if not (isinstance(index, (int, np.integer)) and 0 <= index < dataset.total_episodes):
        raise InvalidArgumentError(
            f"invalid argument `index` = {index!r}: the dataset has episodes 0..{dataset.total_episodes - 1}"
        )
    meta = episode_meta(dataset, range(index + 1))
    trial = meta[index]["trial"]
    first = index
    while first > 0 and meta[first - 1]["trial"] == trial:
        first -= 1
    return list(range(first, index + 1))


def replay_episode(dataset, index: int, env: Optional[gym.Env] = None) -> Dict[str, np.ndarray]:
    """Reproduce episode ``index`` of a pmet dataset: from its trial's seeded reset (the Minari
    ``seed`` of the trial's first episode), replay the recorded actions of the trial's episodes
    up to it, each earlier one followed by the unseeded reset that continued the trial. Returns
    the episode's ``observations`` (the reset's, then each step's), ``rewards``,
    ``terminations`` and ``truncations`` as the env gave them; ``env`` defaults to
    ``dataset.recover_environment()``."""
    own = env is None
    if own:
        env = dataset.recover_environment()
    ids = trial_episodes(dataset, index)
    seed = episode_meta(dataset, [ids[0]])[0].get("seed")
    if seed is None:
        raise InvalidArgumentError(f"episode {ids[0]} starts a trial but has no seed: not a pmet dataset")
    try:
        for k, ep_id in enumerate(ids):
            ep = dataset[ep_id]
            obs, _ = env.reset(seed=seed) if k == 0 else env.reset()
            out = {"observations": [obs], "rewards": [], "terminations": [], "truncations": []}
            for a in ep.actions:
                obs, r, term, trunc, _ = env.step(a)
                out["observations"].append(obs)
                out["rewards"].append(r)
                out["terminations"].append(term)
                out["truncations"].append(trunc)
    finally:
        if own:
            env.close()
    return {k: np.asarray(v) for k, v in out.items()}
