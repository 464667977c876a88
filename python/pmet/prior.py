"""The old path of the map priors, kept for one release: their inference is
:mod:`pmet.agents.prior`, their training :mod:`pmet.learn.prior`."""

from pmet.agents.prior import *  # noqa: F401,F403
from pmet.learn.prior import *  # noqa: F401,F403
