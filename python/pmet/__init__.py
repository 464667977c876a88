"""pmet: the Probabilistic Manipulation Experiment Table (PMET) of "Pushing Using Learned
Manipulation Maps" — one 2-DOF finger pushing one rigid object on a table whose support friction
is unknown and uneven — simulated in Rust on rapier2d.

- ``gymnasium.make("PMETPush-v0")``: the pushing task (:class:`pmet.envs.PMETPushEnv`).
- :class:`pmet.Sim`: the table and the paper's push primitive (low-level API).
- :mod:`pmet.perception`: shape acquisition and localization from the proximity cloud.
- :func:`pmet.evaluate`: the paper's evaluation protocol (:mod:`pmet.evaluation`).
- :class:`pmet.RemoteEnv`: the env in a pmet environment server (``pmet serve``).
- :mod:`pmet.errors`: the exceptions.

The root is thin: importing it registers the envs and loads nothing else of pmet but the
compiled core. Its other names are loaded on first use (a module ``__getattr__``), so that
``import pmet.sim`` or ``import pmet.envs`` never loads the evaluation, the learners or Ray
(``tests/test_imports.py``). The table below names its modules by string, which the import
linter does not follow: no module of the package may use these names through the root, and
``tests/test_imports.py`` checks that none does.
"""

from __future__ import annotations

import importlib
from typing import Any, List

from pmet._core import DEFAULT_MAX_PUSHES as _DEFAULT_MAX_PUSHES
from pmet._core import __version__

_LAZY = {
    "Sim": ("pmet.sim", "Sim"),
    "PushResult": ("pmet.sim", "PushResult"),
    "ForceSummary": ("pmet.sim", "ForceSummary"),
    "scenarios": ("pmet.sim", "scenarios"),
    "load_scenario": ("pmet.sim", "load_scenario"),
    "errors": ("pmet.errors", None),
    "perception": ("pmet.perception", None),
    "agents": ("pmet.agents", None),
    "evaluate": ("pmet.evaluation", "evaluate"),
    "RemoteEnv": ("pmet.envs.remote", "RemoteEnv"),
}
"""The top-level names served lazily: name -> (module, attribute; None for the module itself)."""


def __getattr__(name: str) -> Any:
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'pmet' has no attribute {name!r}") from None
    value = importlib.import_module(module)
    if attr is not None:
        value = getattr(value, attr)
    globals()[name] = value  # the next access is a plain module attribute
    return value


def __dir__() -> List[str]:
    return sorted(set(globals()) | set(__all__))


def _register() -> None:
    import gymnasium

    if "PMETPush-v0" not in gymnasium.registry:
        gymnasium.register(
            id="PMETPush-v0",
            entry_point="pmet.envs:make_env",
            max_episode_steps=_DEFAULT_MAX_PUSHES,
            vector_entry_point="pmet.envs:PMETPushVectorEnv",
        )
    if "PMETPushAngles-v0" not in gymnasium.registry:
        # a new action space, a new id (Gymnasium's convention): the push angle as a third component
        gymnasium.register(
            id="PMETPushAngles-v0",
            entry_point="pmet.envs:make_angles_env",
            max_episode_steps=_DEFAULT_MAX_PUSHES,
            vector_entry_point="pmet.envs:make_angles_vector_env",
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
