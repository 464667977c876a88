"""pmet: the Probabilistic Manipulation Experiment Table (PMET) of "Pushing Using Learned
Manipulation Maps" — one 2-DOF finger pushing one rigid object on a table whose support friction
is unknown and uneven — simulated in Rust on rapier2d.

- ``gymnasium.make("PMETPush-v0")``: the pushing task (:class:`pmet.envs.PMETPushEnv`).
- :class:`pmet.Sim`: the table and the paper's push primitive (low-level API).
- :mod:`pmet.perception`: shape acquisition and localization from the proximity cloud.
- :class:`pmet.RemoteEnv`: the env in a pmet environment server (``pmet serve``).
- :mod:`pmet.errors`: the exceptions.
"""

from pmet import agents, errors, perception  # noqa: F401  (the shim first, see below)
from pmet import evaluate as _evaluate_shim  # noqa: F401
from pmet._core import __version__
from pmet.envs.remote import RemoteEnv
from pmet.evaluation import evaluate
from pmet.sim import ForceSummary, PushResult, Sim, load_scenario, scenarios

# `pmet.evaluate` is the function. Its old module path stays importable (`from pmet.evaluate
# import X`): the module is imported above, before the name is bound to the function, so a
# later `import pmet.evaluate` finds it loaded and leaves the name alone.


def _register() -> None:
    import gymnasium

    if "PMETPush-v0" not in gymnasium.registry:
        gymnasium.register(
            id="PMETPush-v0",
            entry_point="pmet.envs:make_env",
            max_episode_steps=50,
            vector_entry_point="pmet.envs:PMETPushVectorEnv",
        )
    if "PMETPushRemote-v0" not in gymnasium.registry:
        # the server applies the TimeLimit (kwarg max_episode_steps), so none is added here
        gymnasium.register(id="PMETPushRemote-v0", entry_point="pmet.envs.remote:RemoteEnv")


_register()

__all__ = [
    "Sim",
    "PushResult",
    "ForceSummary",
    "scenarios",
    "load_scenario",
    "errors",
    "perception",
    "agents",
    "evaluate",
    "RemoteEnv",
    "__version__",
]
