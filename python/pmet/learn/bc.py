"""Behaviour cloning from a Minari dataset of the map's demonstrations."""

from __future__ import annotations

import json
import os
import sys
import time
from typing import Any, Dict, List, Sequence

import numpy as np

from pmet.errors import InvalidArgumentError
from pmet.learn.envs import ScaledObs, obs_scale, scale_vector
from pmet.learn.models import write_meta


def require_minari():
    """The ``minari`` module, or an ImportError that says how to install it (the ``minari``
    extra). Here, below :mod:`pmet.scale.minari`, which writes the datasets that BC reads."""
    try:
        import minari
    except ImportError as e:
        raise ImportError(f'pmet datasets need Minari ({e}); install it with pip install "pmet[minari]"') from e
    return minari


def episode_meta(dataset, indices: Sequence[int]) -> List[Dict[str, Any]]:
    """The episode metadata of a Minari ``dataset``'s episodes ``indices``, as a list."""
    return list(dataset.storage.get_episode_metadata(indices))


def train_bc(
    dataset_id: str,
    out: str,
    epochs: int = 200,
    seed: int = 0,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    validation: float = 0.1,
    threads: int = 1,
    progress: bool = True,
) -> Dict[str, Any]:
    """Behaviour cloning: fit the policy network of :mod:`pmet.learn`'s PPO (an MLP of 2 × 64,
    tanh, on the fixed-scaled vector observation, :func:`pmet.learn.envs.obs_scale`) to the dataset's
    (observation, action) pairs by mean squared error of its mean action, ``epochs`` passes in
    minibatches of ``batch_size`` (Adam, ``learning_rate``), a ``validation`` share of the
    trials held out for the reported loss. Writes ``model.zip`` (an SB3 PPO model: ``pmet eval
    --agent sb3:OUT`` evaluates it) and ``meta.json`` (dataset, seeds, losses, versions) to
    ``out``; returns the metadata. Needs the ``rl`` extra (torch, Stable-Baselines3)."""
    minari = require_minari()
    from pmet.learn.algos import make_model, require_sb3
    from pmet.learn.training import library_versions, machine_info

    require_sb3()
    import torch
    from stable_baselines3.common.utils import set_random_seed

    dataset, meta_ds = _load_dataset(minari, dataset_id, epochs, batch_size, threads, validation)
    torch.set_num_threads(threads)
    set_random_seed(seed)
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    xs, ys, held = _split_by_trial(dataset, rng, validation)
    x_train, y_train = np.concatenate(xs[False]), np.concatenate(ys[False])
    scale = obs_scale(x_train.shape[1])
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = dataset.recover_environment()
    venv = DummyVecEnv([lambda: ScaledObs(env)])
    model, hp = make_model("ppo", venv, seed, 1)
    policy = model.policy
    loss_of = _fit(policy, x_train, y_train, scale, epochs, batch_size, learning_rate, rng, progress)
    n = len(x_train)
    os.makedirs(out, exist_ok=True)
    model.save(os.path.join(out, "model.zip"))
    x_val = np.concatenate(xs[True]) if xs[True] else None
    meta = {
        "algo": "bc",
        "reward_version": None,  # learnt from the dataset's actions, under no reward
        "dataset": dataset_id,
        "dataset_trial_seeds": meta_ds.get("trial_seeds"),
        # the evaluation refuses to score the clone on the trials it copied
        "trained_trial_seeds": list(meta_ds.get("trial_seeds") or ()),
        "dataset_agent": meta_ds.get("agent"),
        "scenario": meta_ds.get("scenario"),
        "transitions": int(n),
        "validation_trials": sorted(int(t) for t in held),
        "epochs": int(epochs),
        "batch_size": int(batch_size),
        "learning_rate": float(learning_rate),
        "seed": int(seed),
        "train_mse": loss_of(x_train, y_train),
        "validation_mse": loss_of(x_val, np.concatenate(ys[True])) if x_val is not None else None,
        "action_mode": "continuous",
        "obs_mode": "vector",
        "privileged": False,
        "obs_scale": scale.tolist(),
        "policy": json.loads(json.dumps(hp.get("policy_kwargs", {}), default=str)),
        "torch_threads": int(threads),
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "versions": library_versions(),
        "machine": machine_info(),
    }
    _write_meta(out, meta, n, epochs)
    venv.close()
    return meta


def _load_dataset(minari, dataset_id: str, epochs, batch_size, threads, validation):
    """The dataset of ``dataset_id`` and its pmet metadata, after checking the arguments."""
    for name, v, low in (("epochs", epochs, 1), ("batch_size", batch_size, 1), ("threads", threads, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
            raise InvalidArgumentError(f"invalid argument `{name}` = {v!r}: must be an int >= {low}")
    if not (0 <= validation < 1):
        raise InvalidArgumentError(f"invalid argument `validation` = {validation!r}: must be in [0, 1)")
    try:
        dataset = minari.load_dataset(dataset_id)
    except (FileNotFoundError, ValueError) as e:
        raise InvalidArgumentError(f"invalid argument `dataset` = {dataset_id!r}: {e}") from None
    meta_ds = dataset.storage.metadata.get("pmet", {})
    if meta_ds.get("action_mode", "continuous") != "continuous":
        raise InvalidArgumentError(
            f"invalid argument `dataset` = {dataset_id!r}: behaviour cloning needs continuous actions"
        )
    return dataset, meta_ds


def _split_by_trial(dataset, rng, validation: float):
    """The (observation, action) arrays of the dataset's episodes, split by trial: ``xs[True]``
    and ``ys[True]`` those of the held-out ``validation`` share of the trials (drawn from
    ``rng``), ``xs[False]`` and ``ys[False]`` the rest. Returns them and the held-out trials."""
    trials_of = [m["trial"] for m in episode_meta(dataset, range(dataset.total_episodes))]
    trial_ids = sorted(set(trials_of))
    held = set(rng.choice(trial_ids, size=int(round(validation * len(trial_ids))), replace=False).tolist())
    xs: Dict[bool, List[np.ndarray]] = {False: [], True: []}
    ys: Dict[bool, List[np.ndarray]] = {False: [], True: []}
    for ep, trial in zip(dataset.iterate_episodes(), trials_of):
        xs[trial in held].append(np.asarray(ep.observations[:-1], np.float32))
        ys[trial in held].append(np.asarray(ep.actions, np.float32))
    return xs, ys, held


def _fit(policy, x_train, y_train, scale, epochs: int, batch_size: int, learning_rate: float, rng, progress: bool):
    """Fit ``policy``'s mean action to ``y_train`` by mean squared error, ``epochs`` passes in
    minibatches drawn from ``rng`` (Adam); returns the loss function ``loss_of(x, y)``."""
    import torch

    opt = torch.optim.Adam(policy.parameters(), lr=learning_rate)

    def mean_action(x: np.ndarray):
        obs = torch.as_tensor(scale_vector(x, scale))
        return policy.get_distribution(obs).distribution.mean

    def loss_of(x, y) -> float:
        with torch.no_grad():
            return float(torch.mean((mean_action(x) - torch.as_tensor(y)) ** 2))

    n = len(x_train)
    steps = range(epochs)
    if progress:
        from tqdm.auto import tqdm

        steps = tqdm(steps, desc="behaviour cloning", unit="epoch", leave=False)
    for _ in steps:
        order = rng.permutation(n)
        for k in range(0, n, batch_size):
            b = order[k : k + batch_size]
            loss = torch.mean((mean_action(x_train[b]) - torch.as_tensor(y_train[b])) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
    return loss_of


def _write_meta(out: str, meta: Dict[str, Any], n: int, epochs: int) -> None:
    """Write ``meta.json`` beside the model and say what was trained."""
    write_meta(out, meta)
    print(
        f"behaviour cloning: {n} transitions, {epochs} epochs in {meta['wall_time_s']} s; train MSE "
        f"{meta['train_mse']:.4f}, validation MSE {meta['validation_mse']}; wrote {out}/model.zip, meta.json",
        file=sys.stderr,
    )
