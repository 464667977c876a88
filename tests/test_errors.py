"""pmet's exceptions: the class hierarchy, and which one each kind of failure raises."""

import pickle

import pmet
import pytest
from pmet import _core
from pmet.envs import PMETPushEnv, PMETPushVectorEnv
from pmet.errors import (
    InternalError,
    InvalidArgumentError,
    PerceptionError,
    PmetError,
    ScenarioError,
    ServerError,
    SimulationError,
)


def test_the_hierarchy():
    for cls in (ScenarioError, InvalidArgumentError, SimulationError, PerceptionError, InternalError, ServerError):
        assert issubclass(cls, PmetError)
    # bad values are also ValueErrors, as Python users expect
    assert issubclass(InvalidArgumentError, ValueError) and issubclass(ScenarioError, ValueError)
    # a perception failure is not a physics divergence, and neither is a bad value
    for cls in (SimulationError, PerceptionError, InternalError, ServerError):
        assert not issubclass(cls, ValueError)
    assert not issubclass(PerceptionError, SimulationError)
    # the client's 401 and 403 are server errors of their own
    for cls in (pmet.errors.AuthenticationError, pmet.errors.PermissionDeniedError):
        assert issubclass(cls, ServerError) and cls is not ServerError
    # the core raises these very classes
    for name in pmet.errors.__all__:
        assert getattr(_core, name) is getattr(pmet.errors, name)


def test_errors_from_the_core_are_value_errors_and_pickle():
    with pytest.raises(ValueError, match="`length`"):
        pmet.Sim("disc").push((0.0, -0.05), (0.0, 1.0), -1.0)
    with pytest.raises(ValueError, match="unknown scenario"):
        pmet.Sim("no-such-table")
    e = pickle.loads(pickle.dumps(ScenarioError('scenario "x": field `name`: bad')))
    assert type(e) is ScenarioError and str(e) == 'scenario "x": field `name`: bad'


def test_a_scenario_whose_name_is_not_a_string_is_a_scenario_error():
    sc = pmet.load_scenario("disc")
    sc["name"] = 5
    for make in (
        lambda: pmet.Sim(sc),
        lambda: PMETPushEnv(scenario=sc),
        lambda: PMETPushVectorEnv(num_envs=1, scenario=sc),
    ):
        with pytest.raises(ScenarioError, match="field `name`"):
            make()


def test_a_support_region_wholly_outside_the_outline_is_a_scenario_error():
    sc = pmet.load_scenario("peanut-sticky-small")
    foot = sc["object"]["support"]["regions"][2]["shape"]["circle"]
    # the foot's centre taken 10 cm off: the region misses the outline
    foot["center"] = [foot["center"][0] + 0.1, foot["center"][1]]
    with pytest.raises(ScenarioError, match=r"`object\.support\.regions\[2\]\.shape`.*wholly outside") as e:
        pmet.Sim(sc)
    assert "outline frame" in str(e.value) and "body frame" in str(e.value)
    # as one extending partly outside is
    foot["center"], foot["radius"] = [-0.025, 0.0], 0.03
    with pytest.raises(ScenarioError, match=r"`object\.support\.regions\[2\]\.shape`.*extends outside"):
        pmet.Sim(sc)


def test_a_failed_acquisition_is_a_perception_error():
    # scan rows 200 mm apart pass below and above the object: the scan finds nothing, on every
    # one of the task's redrawn tables
    sc = pmet.load_scenario("peanut")
    sc["perception"]["scan_row_spacing"] = 0.2
    env = PMETPushEnv(scenario=sc)
    with pytest.raises(PerceptionError, match="found no object"):
        env.reset(seed=0)
