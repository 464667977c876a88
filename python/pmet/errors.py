"""pmet's exceptions. Every error raised by the Rust core arrives as one of these, and its
message names the offending field or argument and its value.

- ``PmetError``: base class; catch it to catch everything pmet raises.
- ``ScenarioError``: a scenario file or value is invalid (also for unknown scenario names).
  Also a ``ValueError``.
- ``InvalidArgumentError``: an argument is out of range or not finite. Also a ``ValueError``.
- ``SimulationError``: the physics diverged (a non-finite state, the fingertip out of the arm's
  reach).
- ``PerceptionError``: the robot's perception failed: the workspace scan found no object,
  contour following lost the object or did not close its loop, or the shape fit or the
  localization did not converge or explains the cloud badly.
- ``InternalError``: a fault inside pmet that no input caused (a thread pool that could not
  start, an image that could not be encoded, a Rust panic).
- ``ServerError``: the environment server could not start, or a remote call failed on the
  server's side (5xx, or the connection was lost).
- ``AuthenticationError``: the server refused a remote call without a valid bearer token (HTTP
  401). A ``ServerError``.
- ``PermissionDeniedError``: the server refused a remote call that the token may not make (HTTP
  403: another client's instance, a setting an evaluation server fixes, a shutdown without the
  operator's token). A ``ServerError``.

The classes are defined here, in Python, so that ``ScenarioError`` and ``InvalidArgumentError``
can subclass both ``PmetError`` and ``ValueError``; the core (``pmet._core``) raises these very
classes and re-exports them.
"""

__all__ = [
    "PmetError",
    "ScenarioError",
    "InvalidArgumentError",
    "SimulationError",
    "PerceptionError",
    "InternalError",
    "ServerError",
    "AuthenticationError",
    "PermissionDeniedError",
]


class PmetError(Exception):
    """Base class of pmet's errors."""


class ScenarioError(PmetError, ValueError):
    """A scenario file or value is invalid (the message names the field)."""


class InvalidArgumentError(PmetError, ValueError):
    """An argument is out of range or not finite (the message names it)."""


class SimulationError(PmetError):
    """The physics diverged: a non-finite state, or the fingertip out of the arm's reach."""


class PerceptionError(PmetError):
    """The robot's perception failed: the workspace scan found no object, contour following lost
    the object or did not close its loop, or a fit did not converge or explains the cloud
    badly."""


class InternalError(PmetError):
    """A fault inside pmet that no input caused: a thread pool that could not start, an image
    that could not be encoded, a Rust panic."""


class ServerError(PmetError):
    """The environment server could not start or run (bind failure, invalid server setting), or
    a remote call failed on the server's side."""


class AuthenticationError(ServerError):
    """The server refused a remote call: no bearer token, or not one it knows (HTTP 401)."""


class PermissionDeniedError(ServerError):
    """The server refused a remote call that this client's token may not make (HTTP 403): an
    instance of another client, a setting or seed that an evaluation server fixes, a privileged
    observation, or a shutdown without the operator's token."""
