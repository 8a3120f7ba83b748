"""Where the shipped parameters files are, and the default scenario the commands run without ``--config``.

The YAML files of ``config/`` are installed twice: as ROS data
(``share/dobc_ros/config``, found through the ament index after
``colcon build``) and inside the Python package (``dobc_ros/config``, copied by
``setup.py``'s ``build_py``, so a plain ``pip install`` wheel has them). A
source checkout or an editable install reads ``config/`` of the checkout.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .core.errors import ConfigError

PACKAGE = "dobc_ros"
#: the main job's scenario: the paper's Section 6 example with the four changes that make it work
DEFAULT_CONFIG = "paper_sec5_working.yaml"


def _ament_share() -> Path | None:
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory  # type: ignore[import-not-found, unused-ignore]
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory(PACKAGE)) / "config"
    except (PackageNotFoundError, ValueError, OSError):  # OSError: AMENT_PREFIX_PATH not set (no sourced workspace)
        return None


def config_dirs() -> list[Path]:
    """The directories searched for a shipped config, in order (only those that exist).

    1. ``dobc_ros/config`` beside this module (package data of a wheel or a colcon install);
    2. the ament index's ``share/dobc_ros/config`` (a sourced colcon workspace);
    3. ``<sys.prefix>/share/dobc_ros/config`` (the data files of ``pip install``);
    4. ``config/`` of the source checkout this module is imported from (editable installs).
    """
    here = Path(__file__).resolve().parent
    candidates = [here / "config", _ament_share(), Path(sys.prefix) / "share" / PACKAGE / "config", here.parent / "config"]
    out: list[Path] = []
    for c in candidates:
        if c is not None and c.is_dir() and c not in out:
            out.append(c)
    return out


def shipped_config(name: str = DEFAULT_CONFIG) -> Path:
    """The path of the shipped config ``name`` (default: :data:`DEFAULT_CONFIG`).

    Raises
    ------
    ConfigError
        Not found in any of :func:`config_dirs`.
    """
    for d in config_dirs():
        if (d / name).is_file():
            return d / name
    raise ConfigError(f"the shipped config {name} is not installed (searched: {', '.join(map(str, config_dirs())) or 'nothing found'}); "
                      "give one with --config")


def default_config() -> Path:
    """The default scenario's parameters file (``paper_sec5_working.yaml``) as installed; for the launch file's default too."""
    return shipped_config(DEFAULT_CONFIG)


def config_or_default(config: str | None, prog: str, quiet: bool = False) -> str:
    """``config`` itself, or the default scenario when it is None (then said on stderr unless ``quiet``)."""
    if config is not None:
        return config
    path = str(default_config())
    if not quiet:
        print(f"{prog}: using config {path} (the default scenario; choose another with --config)", file=sys.stderr)
    return path
