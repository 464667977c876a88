"""Training the learned forward model of :class:`pmet.agents.prior.ForwardPrior`: a multilayer
perceptron from a push point's geometry to the motion the push gives the object, fitted by
gradient descent (torch, the ``rl`` extra) on single pushes of ``train`` tables, and used by the
map's planner as the prior its entries start from.

**The data.** The greedy map agent runs ``trials`` × ``iterations`` on the training tables
(harness seed ``seed``, 1000 by default, disjoint from every evaluation seed below 1000). On a
fraction ``explore`` of its pushes it pushes a random point by a random length instead, so that
the data cover the points the greedy planner would not choose (a model is asked about every
point, and a planner is drawn to the ones it overrates). Every executed push with a contact
gives one sample: :func:`~pmet.agents.prior.forward_features` at the pushed point, the measured
push length, and the estimated pose change (what the agent sees, not the truth) as the motion of
C in the push's axes, per metre.

**The fit.** The map predicts a push's effect as its length times its entry (eq. 5), so the
model is fitted as the least-squares ``Δ ≈ ℓ · f(x)``: each sample's error per metre weighted
by ℓ², in standardised outputs, with a Huber loss (a lost localization gives an outlier), by
full-batch Adam. Deterministic: the same samples and seed give the same weights, bit for bit
(one torch thread).

**The choice.** The prior's weight (how far the first pushes go and how fast the trial's own
pushes override the model) is chosen by the mean pushes to goal of the prior-started greedy map
on validation tables (harness seed ``seed + 1``), as for the other priors.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from pmet._core import __version__ as pmet_version
from pmet.agents.base import MAX_PUSH, MIN_PUSH
from pmet.agents.map import ManipulationMapAgent, relative_change
from pmet.agents.prior import ForwardPrior, forward_features, to_frame_c
from pmet.errors import InvalidArgumentError
from pmet.evaluation.runner import evaluate
from pmet.learn.prior import TRAIN_SEED, _validation_score


class _PushRecorder(ManipulationMapAgent):
    """The greedy map agent, pushing a random point by a random length on a fraction
    ``explore`` of its pushes (its own seeded draws), recording every executed push as
    (features, length, motion of C per metre in the push's axes)."""

    def __init__(self, sink: List, explore: float, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._sink, self._explore = sink, explore
        self._rng = np.random.default_rng(self.seed)

    def reset_trial(self, info: Dict[str, Any]) -> None:
        super().reset_trial(info)
        self._features = forward_features(self.model)

    def act(self, obs: Any, info: Dict[str, Any]):
        action = super().act(obs, info)
        if self._rng.random() < self._explore:
            k = int(self._rng.integers(len(self.map.push_points)))
            length = float(self._rng.uniform(MIN_PUSH, MAX_PUSH))
            self._planned = k
            action = self._action(k, length)
        return action

    def observe(self, obs: Any, reward: float, terminated: bool, info: Dict[str, Any]) -> None:
        push = info.get("push")
        if (
            push
            and push["status"] == "ok"
            and push["contact_found"]
            and push["measured_length"] > 0
            and not info.get("failure")
        ):
            x, n, t, size = self._features
            k, length = int(push["index"]), float(push["measured_length"])
            delta = relative_change(self._before, np.asarray(info["estimated_pose"]))
            v_c, omega = to_frame_c(delta[None, :] / length, np.asarray(self.model.frame, float))
            y = [float(v_c[0] @ n[k]), float(v_c[0] @ t[k]), float(omega[0] * size)]
            self._sink.append((x[k], length, y))
        super().observe(obs, reward, terminated, info)


def collect_pushes(
    scenarios: Sequence[str], trials: int, iterations: int, seed: int, explore: float, progress: bool = False
) -> Dict[str, np.ndarray]:
    """The push samples of the recording agent on every scenario (``trials`` trials each, harness
    seed ``seed``): ``x`` (m, 18) features, ``length`` (m,) m, ``y`` (m, 3) motion per metre."""
    sink: List = []
    for sc in scenarios:
        evaluate(
            lambda ctx: _PushRecorder(sink, explore, ctx.action_mode, ctx.point_bins, seed=ctx.seed),
            sc,
            trials,
            iterations,
            seed,
            progress=progress,
        )
    if not sink:
        raise InvalidArgumentError("no training push was executed: cannot fit a forward model")
    return {
        "x": np.array([s[0] for s in sink], float),
        "length": np.array([s[1] for s in sink], float),
        "y": np.array([s[2] for s in sink], float),
    }


def fit_forward(
    data: Dict[str, np.ndarray],
    scenarios: List[str],
    hidden: Sequence[int] = (64, 64),
    steps: int = 2000,
    lr: float = 3e-3,
    weight_decay: float = 1e-4,
    seed: int = 0,
) -> ForwardPrior:
    """The perceptron of :class:`ForwardPrior` fitted to ``data`` (:func:`collect_pushes`) as the
    module doc says; its weight is set by the caller."""
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(seed)
    x, y, ell = data["x"], data["y"], data["length"]
    x_mean, x_scale = x.mean(axis=0), np.where(x.std(axis=0) > 1e-12, x.std(axis=0), 1.0)
    w = ell**2 / np.mean(ell**2)
    y_mean = np.average(y, axis=0, weights=w)
    y_scale = np.sqrt(np.average((y - y_mean) ** 2, axis=0, weights=w))
    y_scale = np.where(y_scale > 1e-12, y_scale, 1.0)
    xt = torch.tensor((x - x_mean) / x_scale, dtype=torch.float32)
    yt = torch.tensor((y - y_mean) / y_scale, dtype=torch.float32)
    wt = torch.tensor(w, dtype=torch.float32)[:, None]
    sizes = [x.shape[1], *hidden, 3]
    mods: List[Any] = []
    for i in range(len(sizes) - 1):
        mods.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            mods.append(torch.nn.Tanh())
    net = torch.nn.Sequential(*mods)
    opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=weight_decay)
    for _ in range(steps):
        opt.zero_grad()
        loss = (torch.nn.functional.huber_loss(net(xt), yt, reduction="none", delta=1.0) * wt).mean()
        loss.backward()
        opt.step()
    layers = [
        (m.weight.detach().double().numpy().T.copy(), m.bias.detach().double().numpy().copy())
        for m in net
        if isinstance(m, torch.nn.Linear)
    ]
    return ForwardPrior(
        scenarios=list(scenarios),
        layers=layers,
        x_mean=x_mean,
        x_scale=x_scale,
        y_mean=y_mean,
        y_scale=y_scale,
        y_low=np.percentile(y, 1, axis=0),
        y_high=np.percentile(y, 99, axis=0),
        weight=1.0,
        meta={"final_loss": round(float(loss.detach()), 9)},
    )


def train_forward_prior(
    scenarios: Sequence[str] = ("suite:train",),
    trials: int = 200,
    iterations: int = 10,
    seed: int = TRAIN_SEED,
    validation_scenarios: Sequence[str] = ("suite:validation",),
    validation_trials: int = 20,
    weights: Sequence[float] = (1.0, 2.0, 5.0),
    hidden: Sequence[int] = (64, 64),
    steps: int = 2000,
    explore: float = 0.3,
    progress: bool = True,
    data: Optional[Dict[str, np.ndarray]] = None,
) -> ForwardPrior:
    """Collect the pushes, fit the model and choose its weight among ``weights`` on the
    validation tables (the smaller weight on a tie). ``data``: samples collected before (by
    :func:`collect_pushes` with the same arguments), to skip the collection."""
    for name, value, low in (("trials", trials, 1), ("iterations", iterations, 1), ("steps", steps, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise InvalidArgumentError(f"invalid argument `{name}` = {value!r}: must be an int >= {low}")
    if not 0.0 <= explore <= 1.0:
        raise InvalidArgumentError(f"invalid argument `explore` = {explore!r}: must be a fraction in [0, 1]")
    if not weights or any(not (np.isfinite(w) and w > 0) for w in weights):
        raise InvalidArgumentError(f"invalid argument `weights` = {weights!r}: must be positive weights")
    if data is None:
        data = collect_pushes(scenarios, trials, iterations, seed, explore, progress)
    prior = fit_forward(data, list(scenarios), hidden, steps, seed=seed)
    scores = []
    for w in weights:
        prior.weight = float(w)
        total = _validation_score(prior, validation_scenarios, validation_trials, iterations, seed + 1, progress)
        scores.append({"weight": float(w), "pushes_to_goal": round(total / len(validation_scenarios), 6)})
    prior.weight = min(scores, key=lambda s: (s["pushes_to_goal"], s["weight"]))["weight"]
    prior.meta = {
        "algorithm": "multilayer perceptron (tanh) from push-point geometry to the motion of a push, "
        "fitted by Adam to single pushes of the map agent with random exploration",
        "scenarios": list(scenarios),
        "seed": seed,
        "trials": trials,
        "iterations": iterations,
        "explore": explore,
        "hidden": [int(h) for h in hidden],
        "steps": steps,
        "samples": int(len(data["y"])),
        "validation_seed": seed + 1,
        "validation_trials": validation_trials,
        "validation_scenarios": list(validation_scenarios),
        "validation": scores,
        "pmet_version": pmet_version,
        **prior.meta,
    }
    return prior
