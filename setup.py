"""Shim for setuptools and colcon's ament_python build; the metadata is in pyproject.toml.

* Package data: ``build_py`` copies the repository's ``config/*.yaml|xml`` and the demo bag
  ``bags/walk_5kmh`` into ``exo_core/data/`` of the build, so a wheel (or a colcon build
  without ``--symlink-install``) carries them; ``exo_core.resources`` finds them there, or in
  the checkout itself for an editable install.
* ROS: the ament index marker, ``package.xml`` and the configs under ``share/exo``, where a
  ROS 2 workspace (``ament_index_python``) expects them.
* ``python_requires`` stays a string: colcon reads the configured distribution back with
  ``ast.literal_eval``, which a ``SpecifierSet`` breaks (colcon/colcon-core#584).
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.dist import Distribution

HERE = Path(__file__).resolve().parent
CONFIGS = sorted(p for p in (HERE / "config").glob("*") if p.suffix in {".yaml", ".xml"})
DATA = [*CONFIGS, *sorted((HERE / "bags" / "walk_5kmh").glob("*"))]
DATA_PACKAGE = Path("exo_core") / "data"


class _Distribution(Distribution):
    def parse_config_files(self, *args: object, **kwargs: object) -> None:
        super().parse_config_files(*args, **kwargs)  # type: ignore[arg-type]
        for obj in (self, self.metadata):
            if getattr(obj, "python_requires", None) is not None:
                obj.python_requires = str(obj.python_requires)


class _BuildPy(build_py):
    """``build_py`` plus the shipped data under ``exo_core/data`` (not for editable installs,
    which read the checkout's folders).
    """

    def _data_targets(self) -> list[tuple[Path, Path]]:
        if getattr(self, "editable_mode", False):
            return []
        out = Path(self.build_lib) / DATA_PACKAGE
        return [(src, out / src.relative_to(HERE)) for src in DATA]

    def run(self) -> None:
        super().run()
        for src, dst in self._data_targets():
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        return [*super().get_outputs(include_bytecode), *(str(d) for _, d in self._data_targets())]


setup(
    distclass=_Distribution,
    cmdclass={"build_py": _BuildPy},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/exo"]),
        ("share/exo", ["package.xml"]),
        ("share/exo/config", [str(p.relative_to(HERE)) for p in CONFIGS]),
    ],
)
