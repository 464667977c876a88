"""TQC from demonstrations: sb3-contrib's TQC with a behaviour-cloning step on a teacher's pushes
after each of its own gradient steps (:mod:`pmet.learn.demos`). Importing this module imports
sb3-contrib (the ``rl`` extra); :mod:`pmet.learn` imports it only when it builds such a learner.

A saved model is a plain TQC model (the demonstrations are not in it): ``pmet eval`` loads it as
any ``tqc-her`` model, and a continued run reads the demonstrations back from the run's
``demonstrations.npz``.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import torch as th
from sb3_contrib import TQC

__all__ = ["DemoTQC", "load_demonstrations", "save_demonstrations", "wrapped_errors"]


def save_demonstrations(path: str, obs: Dict[str, np.ndarray], actions: np.ndarray) -> None:
    """``obs`` and ``actions`` as one ``.npz`` (a continued run reads them back)."""
    np.savez_compressed(path, actions=actions, **obs)


def load_demonstrations(path: str) -> Tuple[Dict[str, np.ndarray], np.ndarray]:
    """What :func:`save_demonstrations` wrote: the observations and the actions."""
    with np.load(path) as z:
        return {k: z[k] for k in ("observation", "achieved_goal", "desired_goal")}, z["actions"]


def wrapped_errors(pred: th.Tensor, target: th.Tensor) -> th.Tensor:
    """Each row's squared error between two scaled actions: the outline position ``a₀`` compared
    around the outline (its ±1 ends are the same point, so the difference is taken modulo 2), the
    other components as they are."""
    d0 = pred[:, 0] - target[:, 0]
    d0 = d0 - 2.0 * th.round(d0 / 2.0)
    return d0**2 + th.sum((pred[:, 1:] - target[:, 1:]) ** 2, dim=1)


class DemoTQC(TQC):
    """TQC whose actor, after each of TQC's gradient steps, takes one step of ``bc_weight`` ×
    the :func:`wrapped_errors` of its deterministic action against the teacher's on a minibatch
    of the demonstrations (the batch size), by the actor's own optimizer so that the weight sets
    the balance. With ``q_filter`` a row counts only where the critic's mean quantile rates the
    teacher's action above the actor's (Nair et al. 2018), so the actor may leave the teacher
    where it has learnt better. Without demonstrations (:meth:`set_demonstrations`) it is TQC."""

    def __init__(self, *args: Any, bc_weight: float = 1.0, q_filter: bool = False, **kwargs: Any):
        self.bc_weight, self.q_filter = float(bc_weight), bool(q_filter)
        self._demo_obs: Optional[Dict[str, th.Tensor]] = None
        self._demo_actions: Optional[th.Tensor] = None
        self._demo_arrays: Optional[tuple] = None
        super().__init__(*args, **kwargs)

    def set_demonstrations(self, obs: Dict[str, np.ndarray], actions: np.ndarray) -> None:
        """The demonstrations to clone: goal observations (as the env gives them) and the
        teacher's actions (in the env's action space)."""
        n = len(actions)
        if n == 0 or any(len(v) != n for v in obs.values()):
            raise ValueError(f"demonstrations: {n} actions and observations of {[len(v) for v in obs.values()]}")
        self._demo_arrays = ({k: np.asarray(v, np.float32) for k, v in obs.items()}, np.asarray(actions, np.float32))
        self._demo_obs = {k: th.as_tensor(np.asarray(v, np.float32), device=self.device) for k, v in obs.items()}
        scaled = self.policy.scale_action(np.asarray(actions, np.float32))
        self._demo_actions = th.as_tensor(np.clip(scaled, -1.0, 1.0), device=self.device)

    def save_demonstrations(self, path: str) -> bool:
        """Write the demonstrations to ``path`` (:func:`save_demonstrations`); False if there are
        none."""
        if self._demo_arrays is None:
            return False
        save_demonstrations(path, *self._demo_arrays)
        return True

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        if self._demo_actions is None:
            return super().train(gradient_steps, batch_size)
        losses, kept = [], []
        for _ in range(gradient_steps):
            super().train(1, batch_size)
            loss, share = self._clone_step(batch_size)
            losses.append(loss)
            kept.append(share)
        self.logger.record("train/bc_loss", float(np.mean(losses)))
        self.logger.record("train/q_filter_kept", float(np.mean(kept)))

    def _clone_step(self, batch_size: int):
        """One cloning step on a minibatch drawn by NumPy's global generator (SB3 seeds it);
        returns the loss and the share of rows the Q filter kept."""
        assert self._demo_obs is not None and self._demo_actions is not None
        idx = th.as_tensor(np.random.randint(len(self._demo_actions), size=batch_size))
        obs = {k: v[idx] for k, v in self._demo_obs.items()}
        target = self._demo_actions[idx]
        pred = self.actor(obs, deterministic=True)
        errors = wrapped_errors(pred, target)
        if self.q_filter:
            with th.no_grad():
                q_demo = self.critic(obs, target).mean(dim=(1, 2))
                q_pi = self.critic(obs, pred.detach()).mean(dim=(1, 2))
                keep = (q_demo > q_pi).float()
        else:
            keep = th.ones_like(errors)
        loss = self.bc_weight * th.mean(keep * errors)
        self.actor.optimizer.zero_grad()
        loss.backward()
        self.actor.optimizer.step()
        return float(loss.item()), float(keep.mean().item())

    def _excluded_save_params(self) -> List[str]:
        return [*super()._excluded_save_params(), "_demo_obs", "_demo_actions", "_demo_arrays"]
