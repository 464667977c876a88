"""Train RLlib's PPO on PMETPush-v0 on a Ray cluster (or a local one): the example of
docs/scale-out.md. Needs ``pip install "pmet[ray]"`` on the driver and on every node.

    python examples/rllib_ppo.py --iterations 3                      # a local cluster
    python examples/rllib_ppo.py --address auto --env-runners 62 --envs-per-runner 4 --iterations 500

Each env runner is one Ray actor of one CPU stepping ``--envs-per-runner`` copies of the env;
the learner (PPO's update) runs in the driver. Copies are seeded by pmet.scale.rllib from
(--seed, worker_index, vector_index), so a rerun with the same arguments meets the same tables.
"""

import argparse
import json
import time

import pmet.scale.rllib
import ray
from ray.rllib.algorithms.ppo import PPOConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--address", default=None, help="a Ray cluster ('auto', ray://HOST:10001); none: a local one")
    ap.add_argument("--env-runners", type=int, default=2, help="env runner actors, one CPU each")
    ap.add_argument("--envs-per-runner", type=int, default=2, help="env copies per runner")
    ap.add_argument("--iterations", type=int, default=3, help="PPO training iterations")
    ap.add_argument("--batch", type=int, default=2048, help="env steps per iteration (train_batch_size_per_learner)")
    ap.add_argument("--seed", type=int, default=0, help="base seed of the env copies and of RLlib")
    ap.add_argument("--scenario", default="peanut", help="a shipped scenario")
    ap.add_argument("--checkpoint", default=None, help="save the algorithm here at the end")
    args = ap.parse_args()

    ray.init(address=args.address, include_dashboard=False, logging_level="ERROR")
    config = (
        PPOConfig()
        .environment(
            pmet.scale.rllib.register(),
            env_config={
                "scenario": args.scenario,
                "reward_mode": "dense",  # -1 per push, +1 per centimetre of estimated progress
                "train_wrappers": True,  # pmet.learn's setup: truth withheld, scaled observation
                "seed": args.seed,
            },
        )
        .env_runners(num_env_runners=args.env_runners, num_envs_per_env_runner=args.envs_per_runner)
        .training(
            train_batch_size_per_learner=args.batch,
            minibatch_size=min(256, args.batch),
            num_epochs=10,
            gamma=0.98,
            lambda_=0.95,
            lr=3e-4,
        )
        .rl_module(model_config={"fcnet_hiddens": [64, 64], "fcnet_activation": "tanh"})
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    t0 = time.perf_counter()
    for i in range(args.iterations):
        r = algo.train()
        env = r["env_runners"]
        print(
            json.dumps(
                {
                    "iteration": i + 1,
                    "env_steps": int(r["num_env_steps_sampled_lifetime"]),
                    "episode_return_mean": env.get("episode_return_mean"),
                    "episode_len_mean": env.get("episode_len_mean"),
                    "wall_s": round(time.perf_counter() - t0, 1),
                }
            ),
            flush=True,
        )
    if args.checkpoint:
        print("saved", algo.save(args.checkpoint))
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
