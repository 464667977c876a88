"""A complete agent for ``pmet eval``, to copy and change: a geometric pusher that needs no
learning.

Run it from this folder with::

    pmet eval --agent my_agent:make --trials 2 --iterations 3
    pmet eval --agent examples/my_agent.py:make      # from the repository root

``make(ctx)`` is called once per trial with a ``pmet.agents.AgentContext`` (the observation and
action spaces, the action mode, the scenario's name, the push budget and an agent seed for the
agent's own random draws) and returns a Policy: an object with ``reset_trial(info)``,
``act(obs, info) -> action`` and ``observe(obs, reward, terminated, info)``. It reads the
observation and the estimates in ``info`` (``estimated_pose``, ``goal``, ``model``, ``push``);
the evaluation keeps the ground truth (``pmet.envs.GROUND_TRUTH_KEYS``) out of ``info`` and
scores with it.

The rule: a push along the inward normal n at a point p of the outline moves the object roughly
along n and turns it by about (p × n)/|p|² radians per metre. From the goal offset (observation
items 8–10, in the object frame C) it scores every push point by how well it would move the
object towards the goal and turn it towards the goal orientation, pushes at the best one, and
pushes less as the goal comes closer.
"""

import numpy as np


class GeometricPusher:
    """Greedy geometric pushing in the object frame C (continuous actions)."""

    def __init__(self, turn_weight: float = 0.05, gain: float = 0.6):
        self.turn_weight = turn_weight  # metres of travel worth one radian of turn
        self.gain = gain  # the share of the remaining distance to push for

    def reset_trial(self, info):
        m = info["model"]
        fx, fy, fth = m.frame  # the pose of C in the model frame M
        c, s = np.cos(fth), np.sin(fth)
        to_c = np.array([[c, s], [-s, c]])  # rotates M's axes into C's
        self.points = (m.push_points - [fx, fy]) @ to_c.T
        self.normals = m.push_normals @ to_c.T
        self.turn = np.cross(self.points, self.normals) / np.sum(self.points**2, axis=1)  # rad per m pushed
        self.model = m

    def act(self, obs, info):
        offset, dtheta = np.asarray(obs[8:10], float), float(obs[10])
        score = self.normals @ offset + self.turn_weight * self.turn * dtheta * 0.05
        k = int(np.argmax(score))
        travel = self.gain * np.hypot(np.linalg.norm(offset), self.turn_weight * abs(dtheta))
        length = float(np.clip(travel, 0.0005, 0.030))
        return np.array([self.model.action_for(k), (length - 0.0005) / (0.030 - 0.0005) * 2 - 1], np.float32)

    def observe(self, obs, reward, terminated, info):
        pass  # this agent does not learn


def make(ctx):
    """The factory ``pmet eval --agent my_agent:make`` calls once per trial (``ctx``: the
    trial's ``AgentContext``; this agent needs nothing from it)."""
    return GeometricPusher()
