"""Parameter helpers for the rospy nodes, the Python twin of ``rope_common/node_params.h``: a
parameter is read once at start-up, logged with whether it came from the server or the default, and
refused (``ParamError``, naming it and its value) when it has the wrong type, is out of range or is
not one the node reads; the shipped checkpoints are found through their package, ``rope_models``.

    threads = param("~threads", 1, low=0)
    device = param("~device", "cpu", choices=("cpu", "cuda", "auto"))
    reject_unknown_params()  # after the last read: a misspelt key is an error
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Iterable

MODELS_PACKAGE = "rope_models"

_READ: set[str] = set()  # the private names this process read (its node's)


class ParamError(ValueError):
    """A parameter of the wrong type, out of range, or unknown to the node."""


def _kind(default) -> tuple[tuple[type, ...], str] | None:
    """The types a parameter whose default is ``default`` may have, and their name."""
    if isinstance(default, bool):
        return (bool,), "a bool (true or false)"
    if isinstance(default, int):
        return (int,), "an integer"
    if isinstance(default, float):
        return (int, float), "a number"
    if isinstance(default, str):
        return (str,), "a string"
    return None


def _type_name(value) -> str:
    for kind, name in (
        (bool, "a bool"),
        (int, "an integer"),
        (float, "a number"),
        (str, "a string"),
    ):
        if isinstance(value, kind):
            return name
    return {list: "a list", dict: "a dictionary"}.get(type(value), type(value).__name__)


def check_value(
    name: str,
    value,
    default,
    low: float | None = None,
    high: float | None = None,
    above: float | None = None,
    choices: Iterable | None = None,
):
    """``value`` of the parameter ``name``, converted like ``default`` (an integer is taken for a
    float), or ``ParamError`` naming both when it has another type or breaks a bound: ``low`` and
    ``high`` inclusive, ``above`` exclusive, ``choices`` the allowed values."""
    kind = _kind(default)
    if kind is not None:
        types, expected = kind
        if isinstance(value, bool) and bool not in types or not isinstance(value, types):
            raise ParamError(f"{name} is {value!r} ({_type_name(value)}), expected {expected}")
        if float in types:
            value = float(value)
    if choices is not None and value not in tuple(choices):
        raise ParamError(f"{name} is {value!r}, expected one of {list(choices)}")
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if number and (low is not None or high is not None or above is not None):
        if isinstance(value, float) and math.isnan(value):
            raise ParamError(f"{name} is nan, expected a number")
        if low is not None and value < low:
            raise ParamError(f"{name} is {value!r}, expected at least {low}")
        if high is not None and value > high:
            raise ParamError(f"{name} is {value!r}, expected at most {high}")
        if above is not None and not value > above:
            raise ParamError(f"{name} is {value!r}, expected above {above}")
    return value


def param(
    name: str,
    default,
    low: float | None = None,
    high: float | None = None,
    above: float | None = None,
    choices: Iterable | None = None,
):
    """``rospy.get_param(name, default)``, checked by :func:`check_value` and logged as
    ``name = value`` (marked when the default)."""
    import rospy  # noqa: PLC0415 (the model lookup below needs no master)

    if name.startswith("~"):
        _READ.add(name[1:].split("/")[0])
    is_set = rospy.has_param(name)
    value = check_value(name, rospy.get_param(name, default), default, low, high, above, choices)
    rospy.loginfo("%s = %r%s", name, value, "" if is_set else " (default)")
    return value


def unknown_params(names: Iterable[str], node: str, read: Iterable[str]) -> list[str]:
    """Of the parameter server's ``names``, the private parameters of ``node`` (its resolved
    name) that are not in ``read``, as "~key" (a dictionary counts by its top key)."""
    prefix = node.rstrip("/") + "/"
    keys = {n[len(prefix) :].split("/")[0] for n in names if n.startswith(prefix)}
    return sorted(f"~{k}" for k in keys - set(read))


def reject_unknown_params(outputs: Iterable[str] = ()) -> None:
    """``ParamError`` naming every private parameter set for this node that it never read through
    :func:`param` (nor lists in ``outputs``: parameters it sets itself, which a restart finds)."""
    import rospy  # noqa: PLC0415

    unknown = unknown_params(rospy.get_param_names(), rospy.get_name(), _READ | set(outputs))
    if unknown:
        raise ParamError(
            f"unknown parameter{'s' if len(unknown) > 1 else ''} {' '.join(unknown)} (not read "
            f"by this node; it reads {' '.join('~' + n for n in sorted(_READ))})"
        )


def shipped_model(filename: str) -> str:
    """The path of a checkpoint committed under ``models/`` (the catkin package ``rope_models``).

    @param filename: e.g. ``perception_cpu.pt``.
    @raise FileNotFoundError: the package is not on ROS_PACKAGE_PATH or holds no such file."""
    import rospkg  # noqa: PLC0415

    try:
        folder = pathlib.Path(rospkg.RosPack().get_path(MODELS_PACKAGE))
    except rospkg.ResourceNotFound:
        raise FileNotFoundError(
            f"package {MODELS_PACKAGE} (the repository's models/) is not on ROS_PACKAGE_PATH; "
            "source scripts/env.sh"
        ) from None
    path = folder / filename
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such shipped model in package {MODELS_PACKAGE}")
    return str(path)
