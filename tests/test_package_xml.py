"""Every src/*/package.xml is a valid format 3 manifest whose dependencies rosdep can resolve
and that names everything its package's Python modules import.

- format 3 basics, checked by catkin_pkg's parser (the one rosdep and colcon read manifests
  with) and by the rules below (name = folder, build type, required elements);
- every declared key is in tests/rosdep_keys.txt (keys checked against the rosdep database)
  or is a package of this workspace;
- every import of a package's modules (ast, so nothing is imported) maps, through
  IMPORT_KEYS, to a key its package.xml declares: run-time code needs an exec_depend (or
  depend), tests may use test_depend as well; an import with no rosdep key (PIP_ONLY) must
  be named in the manifest's "pip only" comment, and those from requirements.txt must be
  pinned there;
- the message package depends on every package whose types its fields use.
"""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGES = sorted(p.parent for p in SRC.glob("*/package.xml"))
KNOWN_KEYS_FILE = ROOT / "tests" / "rosdep_keys.txt"

#: import name (top level, or a dotted submodule that needs more) -> rosdep key
IMPORT_KEYS: dict[str, str] = {
    # ROS 2 packages: the key is the package name
    **{name: name for name in (
        "rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "diagnostic_msgs",
        "rosgraph_msgs", "std_srvs", "builtin_interfaces", "rcl_interfaces", "lifecycle_msgs",
        "visualization_msgs", "launch", "launch_ros", "dynamixel_sdk")},
    "rclpy.lifecycle": "lifecycle_msgs",  # the lifecycle services' types
    # Python libraries with a rosdep key
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "numba": "python3-numba",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "pytest": "python3-pytest",
    "tqdm": "python3-tqdm",
    "serial": "python3-serial",
    "rosbags": "python3-rosbags-pip",
    "mcap_ros2": "mcap-ros2-support",
}

#: import name -> PyPI distribution, for libraries that have no rosdep key
PIP_ONLY: dict[str, str] = {
    "mcap": "mcap",
    "zstandard": "zstandard",
    "motioncapture": "motioncapture",
    "pyvicon_datastream": "pyvicon-datastream",
}

#: modules of this repository outside src/ that tests import (run from the source tree only)
REPO_LOCAL = {"ros_helpers", "ccr_nodes", "studies"}

DEPEND_TAGS = {"depend", "build_depend", "build_export_depend", "buildtool_depend",
               "buildtool_export_depend", "exec_depend", "test_depend", "doc_depend"}
FORMAT3_TAGS = DEPEND_TAGS | {"name", "version", "description", "maintainer", "license",
                              "url", "author", "conflict", "replace", "group_depend",
                              "member_of_group", "export"}
RUN_TAGS = {"depend", "exec_depend"}
TEST_TAGS = RUN_TAGS | {"test_depend"}

_PIP_COMMENT = re.compile(r"pip only(?P<optional>, optional)?\s*\([^)]*\):\s*(?P<names>[^\n]+)")


def known_keys() -> set[str]:
    lines = KNOWN_KEYS_FILE.read_text().splitlines()
    return {s for line in lines if (s := line.split("#", 1)[0].strip())}


def requirement_names() -> set[str]:
    names = set()
    for line in (ROOT / "requirements.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            names.add(_norm(re.split(r"[=<>!~\[; ]", line, maxsplit=1)[0]))
    return names


def _norm(dist: str) -> str:
    return re.sub(r"[-_.]+", "-", dist).lower()


class Manifest:
    """One package.xml: its elements, its dependencies by tag and its pip-only comments."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.rel = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
        parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
        self.root = ET.parse(path, parser).getroot()
        self.deps: dict[str, list[str]] = {}
        for el in self.root:
            if isinstance(el.tag, str) and el.tag in DEPEND_TAGS:
                self.deps.setdefault(el.tag, []).append((el.text or "").strip())
        self.pip: dict[str, bool] = {}  # PyPI name -> optional (not from requirements.txt)
        for el in self.root.iter():
            if el.tag is ET.Comment:
                for m in _PIP_COMMENT.finditer(el.text or ""):
                    for name in re.split(r"[,\s]+", m.group("names").strip()):
                        if name:
                            self.pip[_norm(name)] = bool(m.group("optional"))

    def declared(self, tags: set[str]) -> set[str]:
        return {k for t in tags for k in self.deps.get(t, [])}


def manifest(pkg: Path) -> Manifest:
    return Manifest(pkg / "package.xml")


def python_files(pkg: Path) -> Iterator[Path]:
    for f in sorted(pkg.rglob("*.py")):
        if f.name != "setup.py":  # the build's own file (ament_python provides setuptools)
            yield f


def imports(path: Path) -> set[str]:
    """Every module name an import statement of the file names (absolute imports only)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
    return out


def required_keys(module: str, own: str, workspace: set[str]) -> tuple[list[str], str | None]:
    """(rosdep keys, PyPI name if pip-only) an import needs; ValueError for an unknown one."""
    top = module.split(".")[0]
    if top in sys.stdlib_module_names or top == "__future__" or top == own:
        return [], None
    if top in workspace:
        return [top], None
    if top in PIP_ONLY:
        return [], PIP_ONLY[top]
    if top not in IMPORT_KEYS:
        raise ValueError(top)
    keys = [IMPORT_KEYS[top]]
    parts = module.split(".")
    keys += [IMPORT_KEYS[d] for i in range(2, len(parts) + 1)
             if (d := ".".join(parts[:i])) in IMPORT_KEYS]
    return keys, None


def is_test_file(pkg: Path, f: Path) -> bool:
    return "test" in f.relative_to(pkg).parts[:-1]


def import_problems(pkg: Path, manifest_path: Path | None = None) -> list[str]:
    """What the package's imports need and its package.xml (or the manifest at
    ``manifest_path``) does not give, one line each."""
    m = Manifest(manifest_path or pkg / "package.xml")
    workspace = {p.name for p in PACKAGES}
    problems: list[str] = []
    for f in python_files(pkg):
        test = is_test_file(pkg, f)
        have = m.declared(TEST_TAGS if test else RUN_TAGS)
        where = f.relative_to(ROOT)
        for module in sorted(imports(f)):
            if module.split(".")[0] in REPO_LOCAL:
                if not test:
                    problems.append(f"{where}: imports {module}, which only the source tree "
                                    "has (a test helper), outside test/")
                elif module.split(".")[0] == "studies":
                    problems.append(f"{where}: imports {module}: a package's tests run where "
                                    "studies/ is not (an install); test a study in tests/")
                continue
            try:
                keys, pip = required_keys(module, pkg.name, workspace)
            except ValueError:
                problems.append(f"{where}: imports {module}: not in IMPORT_KEYS or PIP_ONLY "
                                "of tests/test_package_xml.py (add its rosdep key, checked "
                                "against the rosdep database)")
                continue
            tag = "test_depend (or exec_depend)" if test else "exec_depend"
            problems += [f"{where}: imports {module}: needs <{tag}>{k}</...> in "
                         f"{m.rel}" for k in keys if k not in have]
            if pip is not None and _norm(pip) not in m.pip:
                problems.append(f"{where}: imports {module}: {pip} has no rosdep key; name it "
                                f"in a 'pip only (...)' comment of {m.rel}")
    return problems


# ----------------------------------------------------------------------------- the tests
def test_every_package_is_checked() -> None:
    assert {p.name for p in PACKAGES} >= {"ccr_msgs", "ccr_model", "ccr_common",
                                          "ccr_controller", "ccr_sim", "ccr_vicon_bridge",
                                          "ccr_dynamixel_driver", "ccr_bringup"}


@pytest.mark.parametrize("pkg", PACKAGES, ids=[p.name for p in PACKAGES])
def test_package_xml_is_valid_format_3(pkg: Path) -> None:
    from catkin_pkg.package import parse_package

    parsed = parse_package(str(pkg / "package.xml"))  # raises InvalidPackage
    parsed.validate()
    assert parsed.package_format == 3
    m = manifest(pkg)
    root = m.root
    assert root.tag == "package" and root.get("format") == "3"
    tags = [el.tag for el in root if isinstance(el.tag, str)]
    assert set(tags) <= FORMAT3_TAGS, set(tags) - FORMAT3_TAGS
    assert tags[:3] == ["name", "version", "description"], tags[:3]
    for one in ("name", "version", "description"):
        assert tags.count(one) == 1, one
    assert root.findtext("name") == pkg.name
    assert re.fullmatch(r"[a-z][a-z0-9_]*", pkg.name)
    assert re.fullmatch(r"\d+\.\d+\.\d+", root.findtext("version") or "")
    maintainers = root.findall("maintainer")
    assert maintainers and all(x.get("email") and (x.text or "").strip() for x in maintainers)
    assert [x for x in root.findall("license") if (x.text or "").strip()]
    for tag, keys in m.deps.items():
        dup = sorted({k for k in keys if keys.count(k) > 1})
        assert not dup, f"{tag} lists {dup} twice"
        assert all(keys), f"an empty <{tag}>"
    build_type = root.findtext("export/build_type")
    if build_type == "ament_python":
        assert (pkg / "setup.py").is_file() and (pkg / "resource" / pkg.name).is_file()
    else:
        assert build_type == "ament_cmake", build_type
        assert (pkg / "CMakeLists.txt").is_file()
        assert "ament_cmake" in m.declared({"buildtool_depend"})


@pytest.mark.parametrize("pkg", PACKAGES, ids=[p.name for p in PACKAGES])
def test_every_declared_key_is_a_rosdep_key(pkg: Path) -> None:
    m = manifest(pkg)
    allowed = known_keys() | {p.name for p in PACKAGES}
    unknown = sorted(m.declared(DEPEND_TAGS) - allowed)
    assert not unknown, (f"{m.rel}: {unknown} are not rosdep keys known in "
                         f"{KNOWN_KEYS_FILE.relative_to(ROOT)} (a PyPI-only library goes in "
                         "the 'pip only' comment instead)")


@pytest.mark.parametrize("pkg", PACKAGES, ids=[p.name for p in PACKAGES])
def test_pip_only_names_come_from_requirements(pkg: Path) -> None:
    m = manifest(pkg)
    pinned = requirement_names()
    missing = sorted(n for n, optional in m.pip.items() if not optional and n not in pinned)
    assert not missing, f"{m.rel}: pip only {missing}, not in requirements.txt"


@pytest.mark.parametrize("pkg", PACKAGES, ids=[p.name for p in PACKAGES])
def test_every_import_is_declared(pkg: Path) -> None:
    problems = import_problems(pkg)
    assert not problems, "\n".join(problems)


def test_message_package_depends_on_its_field_types() -> None:
    pkg = SRC / "ccr_msgs"
    used = set()
    for f in (pkg / "msg").glob("*.msg"):
        for line in f.read_text().splitlines():
            field = line.split("#", 1)[0].split()
            if field and "/" in field[0]:
                used.add(field[0].split("/")[0])
    assert used, "no field of another package: the check would be empty"
    missing = sorted(used - manifest(pkg).declared({"depend", "build_depend"}))
    assert not missing, f"ccr_msgs uses types of {missing} without a <depend>"


def test_import_check_sees_a_missing_depend(tmp_path: Path) -> None:
    """The checker itself: the same package with one key dropped from its manifest fails."""
    pkg = SRC / "ccr_model"
    assert not import_problems(pkg)
    line = "<exec_depend>python3-scipy</exec_depend>"
    text = (pkg / "package.xml").read_text()
    assert line in text
    broken = tmp_path / "package.xml"
    broken.write_text(text.replace(line, ""))
    problems = import_problems(pkg, broken)
    assert problems and all("python3-scipy" in p for p in problems), problems
