"""pmet: the Probabilistic Manipulation Experiment Table (PMET) of "Pushing Using Learned
Manipulation Maps" — one 2-DOF finger pushing one rigid object on a table whose support friction
is unknown and uneven — simulated in Rust on rapier2d.

- :class:`pmet.Sim`: the table and the paper's push primitive (low-level API).
- :mod:`pmet.perception`: shape acquisition and localization from the proximity cloud.
- :mod:`pmet.errors`: the exceptions.
"""

from pmet import errors, perception
from pmet._core import __version__
from pmet.sim import ForceSummary, PushResult, Sim, load_scenario, scenarios

__all__ = ["Sim", "PushResult", "ForceSummary", "scenarios", "load_scenario", "errors", "perception", "__version__"]
