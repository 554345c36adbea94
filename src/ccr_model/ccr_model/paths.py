"""Where a package's shipped config files are: next to the sources, or in the install share.

In the venv the packages are installed editable, so `src/<pkg>/config/` is next to the module;
after `colcon build` the files are in `<prefix>/share/<pkg>/config/` (ament_index needs
AMENT_PREFIX_PATH, which the venv does not set, so the path is derived from the module's place).
"""

from __future__ import annotations

from pathlib import Path


def package_share_file(module_file: str, package: str, relative: str) -> Path:
    """<relative> (e.g. config/x.yaml, launch/y.yaml) of package, found from one of its
    modules (pass __file__)."""
    here = Path(module_file).resolve().parent
    candidates = (here.parent / relative,
                  # <prefix>/lib/pythonX.Y/site-packages/<pkg>/ -> <prefix>/share/<pkg>/
                  here.parents[3] / "share" / package / relative)
    for candidate in candidates:
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f"{package}'s {relative} was not found next to the package "
                            f"({here}) nor in its install share directory")


def package_config_file(module_file: str, package: str, name: str) -> Path:
    """config/<name> of package, found from one of its modules (pass __file__)."""
    return package_share_file(module_file, package, f"config/{name}")
