"""The old path of :mod:`pmet.evaluation`, kept for one release: ``from pmet.evaluate import X``
works; ``pmet.evaluate`` itself is the function :func:`pmet.evaluation.evaluate`."""

from pmet.evaluation import *  # noqa: F401,F403
