"""Parameter helpers for the rospy nodes, the Python twin of ``rope_common/node_params.h``: a
parameter is read once at start-up and logged with whether it came from the server or the default;
the shipped checkpoints are found through their package, ``rope_models``."""

from __future__ import annotations

import pathlib

MODELS_PACKAGE = "rope_models"


def param(name: str, default):
    """``rospy.get_param(name, default)``, logged as ``name = value`` (marked when the default)."""
    import rospy  # noqa: PLC0415 (the model lookup below needs no master)

    value = rospy.get_param(name, default)
    rospy.loginfo("%s = %r%s", name, value, " (default)" if value == default else "")
    return value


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
