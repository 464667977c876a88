"""The old path of :mod:`pmet.scale.rllib`, kept for one release."""

from pmet.scale.rllib import *  # noqa: F401,F403
