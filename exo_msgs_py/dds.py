"""Keep Fast DDS on loopback: the profile every test, benchmark and the demo use.

Call :func:`configure_loopback` before the first ``rclpy.init()`` of the process. Fast DDS
reads ``FASTRTPS_DEFAULT_PROFILES_FILE`` once, when the first participant is created, so
setting it later has no effect (and :func:`configure_loopback` then raises).
"""


import os
import sys
from pathlib import Path

from exo_core import resources
from exo_core.errors import ConfigError

PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
RANGE_ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"
OVERRIDE_ENV = "EXO_FASTDDS_PROFILE"
"""Environment variable that may name another profile file to use instead of the bundled one."""

_BUNDLED = resources.config_file("fastdds_localhost.xml")
SHM_PROFILE = _BUNDLED.with_name("fastdds_localhost_shm.xml")
"""The loopback profile plus shared memory (host-only too): for live runs at high rates."""


class DdsConfigError(ConfigError):
    """The DDS environment cannot be set up as asked."""


def loopback_profile_path() -> Path:
    """Return the loopback-only Fast DDS profile (shipped ``config/fastdds_localhost.xml``).

    ``$EXO_FASTDDS_PROFILE`` overrides the location.

    Raises:
        DdsConfigError: if the file does not exist.
    """
    path = Path(os.environ.get(OVERRIDE_ENV) or _BUNDLED).resolve()
    if not path.is_file():
        msg = (
            f"Fast DDS loopback profile not found at {path}; reinstall exo (the profile is "
            f"package data) or set {OVERRIDE_ENV}"
        )
        raise DdsConfigError(msg)
    return path


def _rclpy_initialized() -> bool:
    rclpy = sys.modules.get("rclpy")
    if rclpy is None:
        return False
    try:
        return bool(rclpy.ok())
    except Exception:  # a half-imported or shut-down rclpy counts as not initialised
        return False


def configure_loopback(*, profile: Path | None = None) -> Path:
    """Point Fast DDS at the loopback-only profile; call before ``rclpy.init()``.

    Sets ``FASTRTPS_DEFAULT_PROFILES_FILE`` to the profile, ``ROS_AUTOMATIC_DISCOVERY_RANGE``
    to ``LOCALHOST`` and, if unset, ``RMW_IMPLEMENTATION`` to ``rmw_fastrtps_cpp`` (the profile
    is a Fast DDS one). Idempotent.

    Args:
        profile: Profile file to use; default :func:`loopback_profile_path`.

    Returns:
        The absolute path of the profile in use.

    Raises:
        DdsConfigError: if the profile is missing, or if rclpy is already initialised in this
            process with a different (or no) profile: the setting would be silently ignored.
    """
    path = Path(profile).resolve() if profile is not None else loopback_profile_path()
    current = os.environ.get(PROFILE_ENV)
    if _rclpy_initialized() and (current is None or Path(current).resolve() != path):
        msg = (
            f"rclpy is already initialised with {PROFILE_ENV}={current!r}; "
            "call exo_msgs_py.dds.configure_loopback() before rclpy.init()"
        )
        raise DdsConfigError(msg)
    os.environ[PROFILE_ENV] = str(path)
    os.environ[RANGE_ENV] = "LOCALHOST"
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return path
