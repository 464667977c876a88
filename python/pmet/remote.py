"""The old path of :mod:`pmet.envs.remote`, kept for one release."""

from pmet.envs.remote import *  # noqa: F401,F403
