"""The files exo ships: DDS profiles, configs, the actuator catalogue, the demo bag, messages.

Installed from a wheel (or a colcon build without ``--symlink-install``) they are package data
under ``exo_core/data/``, which ``setup.py`` copies there from the repository's ``config/``
and ``bags/walk_5kmh/`` at build time; from a source checkout (editable install) they are
those folders themselves. Either way they are found through :mod:`importlib.resources`, never
relative to the current directory. The message definitions are ``exo_msgs_py/msg/*.msg``.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from exo_core.errors import ExoError

DEMO_BAG_NAME = "walk_5kmh"
"""The bundled demo bag (a 10 s synthetic walk with ground truth), also in every install."""


class ResourceError(ExoError):
    """A file exo ships is missing from this installation."""


def _package_path(package: str) -> Path:
    root = files(package)
    if not isinstance(root, Path):  # a zip import: the bag must be a real folder
        raise ResourceError(f"{package} is not installed as plain files ({root}); reinstall it")
    return root


def data_root() -> Path:
    """The folder holding ``config/`` and ``bags/``: the installed package data, or the
    repository root of a source checkout.
    """
    installed = _package_path("exo_core") / "data"
    if installed.is_dir():
        return installed
    return _package_path("exo_core").parent


def config_file(name: str) -> Path:
    """A shipped file of ``config/`` (``demo.yaml``, ``actuators.yaml``,
    ``fastdds_localhost.xml``, ...); whoever reads it reports a missing file.
    """
    return data_root() / "config" / name


def demo_bag() -> Path:
    """The demo bag folder (``bags/walk_5kmh``)."""
    return data_root() / "bags" / DEMO_BAG_NAME


def msg_dir() -> Path:
    """The folder of the ``exo_msgs`` ``.msg`` definitions (``exo_msgs_py/msg``)."""
    return _package_path("exo_msgs_py") / "msg"
