"""The old path of :mod:`pmet.scale.minari` and :mod:`pmet.learn.bc`, kept for one release."""

from pmet.learn.bc import *  # noqa: F401,F403
from pmet.scale.minari import *  # noqa: F401,F403
