"""``pmet bench-train``: PPO's training pushes per second on one Gymnasium env against the
native vector env (needs the ``rl`` extra)."""

from __future__ import annotations

from typing import Dict

from pmet.bench.env import alternate
from pmet.learn.algos import PPO_PARAMS, make_model, require_sb3
from pmet.learn.envs import TRAIN_SEED_OFFSET
from pmet.learn.training import make_venv

__all__ = ["main"]


def main(
    scenario: str = "peanut",
    num_envs: int = 8,
    pushes: int = 16_384,
    chunk: int = 4096,
    seed: int = 0,
    threads: int = 1,
) -> Dict[str, float]:
    """PPO's training pushes per second with the same hyperparameters on one Gymnasium env
    (SB3's ``DummyVecEnv``) and on :class:`pmet.learn.vecenv.SB3VecEnv` with ``num_envs`` envs, side by side:
    each side trains ``chunk`` pushes at a time, alternating (the order reversing every round),
    until each has trained ``pushes``. Prints and returns both rates and their ratio."""
    require_sb3()
    import torch
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(threads)
    sides = {"single env": 1, f"vector env ({num_envs})": num_envs}

    def job(n_envs: int):
        set_random_seed(seed)
        venv = make_venv("ppo", scenario, n_envs)
        model, _ = make_model("ppo", venv, seed, pushes)
        venv.seed(TRAIN_SEED_OFFSET + seed)
        yield
        done = 0
        while done < pushes:
            model.learn(total_timesteps=chunk, reset_num_timesteps=done == 0)
            done = int(model.num_timesteps)
            yield True
        job.done[n_envs] = done
        yield False
        venv.close()

    job.done = {}
    walls = alternate({name: job(n) for name, n in sides.items()})
    rates = {name: job.done[n] / walls[name] for name, n in sides.items()}
    single, vector = rates.values()
    print(
        f"PPO training on '{scenario}' ({PPO_PARAMS['n_steps']} steps per env per update, torch threads {threads}), "
        f"{pushes} pushes a side in alternating chunks of {chunk}:"
    )
    for name, r in rates.items():
        print(f"  {name:>16}: {r:7.0f} pushes/s ({job.done[sides[name]]} pushes in {walls[name]:.1f} s)")
    print(f"  vector / single: {vector / single:.2f}x (target >= 1.8x at 8 envs)")
    return {**rates, "ratio": vector / single}
