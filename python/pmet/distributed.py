"""The old path of :mod:`pmet.scale.ray` and :mod:`pmet.evaluation.sweep`, kept for one release."""

from pmet.evaluation.sweep import *  # noqa: F401,F403
from pmet.scale.ray import *  # noqa: F401,F403
