"""The old path of :mod:`pmet.learn.her` (models saved before name its buffer here), kept for one release."""

from pmet.learn.her import *  # noqa: F401,F403
