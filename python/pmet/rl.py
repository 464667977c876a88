"""The old path of :mod:`pmet.learn` (and of :mod:`pmet.bench.learners`), kept for one release."""

from pmet.bench.learners import *  # noqa: F401,F403
from pmet.learn import *  # noqa: F401,F403


def __getattr__(name: str):
    if name in ("SB3VecEnv", "PMETVecEnv"):  # its module imports SB3: loaded on first use
        from pmet.learn.vecenv import SB3VecEnv

        return SB3VecEnv
    raise AttributeError(f"module 'pmet.rl' has no attribute {name!r}")
