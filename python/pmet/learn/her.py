"""The HER replay buffer of :mod:`pmet.learn`. Importing this module imports Stable-Baselines3
(the ``rl`` extra); :mod:`pmet.learn` imports it only when it builds a HER learner."""

from __future__ import annotations

from typing import Any

from stable_baselines3 import HerReplayBuffer

__all__ = ["PenaltyHerReplayBuffer"]


class PenaltyHerReplayBuffer(HerReplayBuffer):
    """SB3's ``HerReplayBuffer`` keeping of each transition's info the ``failure_penalty``, SB3's
    ``TimeLimit.truncated`` (which the buffer's own ``add`` reads) and, on a suite split, the
    ``goal_model`` of the trial's table, and handing them to ``compute_reward`` when it
    relabels a goal (``copy_info_dict``), so that a relabelled failure costs what the env
    charged and a relabelled goal is judged on its own table's model; SB3's default passes
    empty infos. A trial's transitions share one ``goal_model`` array, so keeping it costs a
    reference per transition."""

    def __init__(self, *args: Any, **kwargs: Any):
        kwargs["copy_info_dict"] = True
        super().__init__(*args, **kwargs)

    def add(self, obs, next_obs, action, reward, done, infos) -> None:  # type: ignore[override]
        kept = [
            {
                "failure_penalty": float(i.get("failure_penalty", 0.0)),
                "TimeLimit.truncated": bool(i.get("TimeLimit.truncated", False)),
                **({"goal_model": i["goal_model"]} if i.get("goal_model") is not None else {}),
            }
            for i in infos
        ]
        super().add(obs, next_obs, action, reward, done, kept)
