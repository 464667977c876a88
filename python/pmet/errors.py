"""pmet's exceptions. Every error raised by the Rust core arrives as one of these, and its
message names the offending field or argument and its value.

- ``PmetError``: base class.
- ``ScenarioError``: a scenario file or value is invalid (also for unknown scenario names).
- ``InvalidArgumentError``: an argument is out of range or not finite.
- ``SimulationError``: the simulation diverged or hit an internal error.
- ``ServerError``: the environment server could not start, or a remote call failed on the
  server's side (5xx, or the connection was lost).

``ScenarioError`` and ``InvalidArgumentError`` are also ``ValueError`` subclasses in spirit; catch
``pmet.errors.PmetError`` to catch everything pmet raises.
"""

from pmet._core import InvalidArgumentError, PmetError, ScenarioError, ServerError, SimulationError

__all__ = ["PmetError", "ScenarioError", "InvalidArgumentError", "SimulationError", "ServerError"]
