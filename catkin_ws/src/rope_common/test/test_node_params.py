"""rope_common.node_params without a master: the type and range checks, and which of the
server's names count as unknown to a node (the node-level behaviour, with a real master and the
real nodes, is rope_bringup's test_loud_params.py)."""

import math

import pytest

from rope_common.node_params import ParamError, check_value, unknown_params

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


@pytest.mark.parametrize(
    ("value", "default", "message"),
    [
        ("fast", 1.0, "~rate is 'fast' (a string), expected a number"),
        (True, 1.0, "~rate is True (a bool), expected a number"),
        (2.5, 1, "~rate is 2.5 (a number), expected an integer"),
        (1, True, "~rate is 1 (an integer), expected a bool (true or false)"),
        (3, "gmm", "~rate is 3 (an integer), expected a string"),
        ([1, 2], 1.0, "~rate is [1, 2] (a list), expected a number"),
    ],
)
def test_a_value_of_the_wrong_type_is_refused_naming_it(value, default, message):
    with pytest.raises(ParamError) as error:
        check_value("~rate", value, default)
    assert str(error.value) == message


def test_an_integer_is_taken_for_a_float_and_converted():
    value = check_value("~rate", 2, 1.0)
    assert value == 2.0 and isinstance(value, float)


@pytest.mark.parametrize(
    ("value", "bounds", "message"),
    [
        (-1, {"low": 0}, "~n is -1, expected at least 0"),
        (9, {"high": 8}, "~n is 9, expected at most 8"),
        (0.0, {"above": 0.0}, "~n is 0.0, expected above 0.0"),
        (math.nan, {"low": 0.0}, "~n is nan, expected a number"),
        (4, {"choices": (1, 8)}, "~n is 4, expected one of [1, 8]"),
    ],
)
def test_a_value_out_of_range_is_refused_naming_it(value, bounds, message):
    default = 1.0 if isinstance(value, float) else 1
    with pytest.raises(ParamError) as error:
        check_value("~n", value, default, **bounds)
    assert str(error.value) == message


def test_values_in_range_pass():
    assert check_value("~n", 0, 1, low=0, high=8) == 0
    assert check_value("~n", 8, 1, choices=(1, 8)) == 8
    assert check_value("~path", "", "") == ""
    assert check_value("~anything", [1, "a"], None) == [1, "a"]  # no default: no type to check


def test_unknown_params_are_the_node_keys_it_did_not_read():
    names = [
        "/sim_node/seed",
        "/sim_node/domian",
        "/sim_node/rope_overrides/0",  # a list or a dictionary counts by its top key
        "/sim_node_2/other",  # another node whose name starts alike
        "/workspace_m",
    ]
    assert unknown_params(names, "/sim_node", {"seed", "rope_overrides"}) == ["~domian"]
    assert unknown_params(names, "/sim_node", {"seed", "rope_overrides", "domian"}) == []
