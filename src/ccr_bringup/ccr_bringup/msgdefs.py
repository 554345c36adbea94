"""ROS 2 message definitions for MCAP schemas, in the ``ros2msg`` encoding (no ROS import).

A schema's text is the complete definition of one type: the type's own ``.msg`` file, then
every type it depends on (recursively, each once), each after a two-line delimiter, one line
of 80 ``=`` and one ``MSG: <pkg>/<Type>`` line. That is what rosbag2 writes and what readers
such as mcap_ros2 and Foxglove parse. The ``.msg`` files are found the way rosidl installs
them: ``<prefix>/share/<pkg>/msg/<Type>.msg`` for a prefix on AMENT_PREFIX_PATH, else the
interpreter's prefix (the venv, where ccr_msgs and the ROS wheels put their share/ folders).
"""

from __future__ import annotations

import os
import re
import sys
import threading
from pathlib import Path

SCHEMA_ENCODING = "ros2msg"
DELIMITER = "=" * 80
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
_NAME = r"[A-Za-z][A-Za-z0-9_]*"
_FULL = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")


class DefinitionNotFoundError(LookupError):
    """No .msg file for a type on any prefix searched; the message names the type and paths."""


def split_type(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, "msg", Type); ValueError for anything else."""
    m = _FULL.match(type_name.strip())
    if not m:
        raise ValueError(f"not a ROS type name (pkg/msg/Type): {type_name!r}")
    return m.group(1), m.group(2) or "msg", m.group(3)


def full_type(type_name: str) -> str:
    """The canonical ``pkg/msg/Type`` spelling of a type name."""
    pkg, ns, name = split_type(type_name)
    return f"{pkg}/{ns}/{name}"


def search_prefixes() -> list[Path]:
    """Install prefixes to search: AMENT_PREFIX_PATH (in order), then the interpreter's."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for extra in (sys.prefix, sys.base_prefix):
        if Path(extra) not in prefixes:
            prefixes.append(Path(extra))
    return prefixes


def find_definition_file(type_name: str, prefixes: list[Path] | None = None) -> Path:
    pkg, ns, name = split_type(type_name)
    prefixes = search_prefixes() if prefixes is None else prefixes
    tried = []
    for prefix in prefixes:
        path = prefix / "share" / pkg / ns / f"{name}.msg"
        tried.append(str(path))
        if path.is_file():
            return path
    raise DefinitionNotFoundError(f"no .msg definition of {type_name}; looked in: "
                                  + ", ".join(tried))


def field_types(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text as ``pkg/Type`` (constants and comments skipped).

    A type without a package refers to the message's own package (``Point`` in
    geometry_msgs/PointStamped is geometry_msgs/Point); ``Header`` alone is std_msgs/Header,
    as in the ROS 1 convention rosidl still accepts.
    """
    found: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2:
            continue
        if "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
            continue  # a constant: always primitive
        base = re.sub(r"\[.*\]$", "", parts[0])  # T[], T[3], T[<=5]
        base = base.split("<=", 1)[0]            # string<=10
        if base in PRIMITIVES:
            continue
        if "/" in base:
            pkg, _, name = split_type(base)
            dep = f"{pkg}/{name}"
        elif base == "Header":
            dep = "std_msgs/Header"
        else:
            dep = f"{package}/{base}"
        if dep not in found:
            found.append(dep)
    return found


class DefinitionLibrary:
    """Builds and caches complete ``ros2msg`` definitions (thread-safe)."""

    def __init__(self, prefixes: list[Path] | None = None) -> None:
        self.prefixes = search_prefixes() if prefixes is None else list(prefixes)
        self._texts: dict[str, str] = {}
        self._full: dict[str, str] = {}
        self._lock = threading.Lock()

    def text_of(self, type_name: str) -> str:
        """The bare .msg text of one type (cached)."""
        key = full_type(type_name)
        if key not in self._texts:
            self._texts[key] = find_definition_file(key, self.prefixes).read_text()
        return self._texts[key]

    def definition(self, type_name: str) -> str:
        """The complete ros2msg definition of ``type_name`` (``pkg/msg/Type`` or ``pkg/Type``).

        Dependencies follow depth-first in sorted name order, each once, like rosbag2.
        """
        key = full_type(type_name)
        with self._lock:
            cached = self._full.get(key)
            if cached is not None:
                return cached
            seen: set[str] = set()

            def expand(name: str, depth: int) -> str:
                if depth > 50:
                    raise RecursionError(f"message definition of {type_name} nests too deep")
                pkg = split_type(name)[0]
                text = self.text_of(name)
                out = text
                for dep in sorted(field_types(text, pkg)):
                    if dep in seen:
                        continue
                    seen.add(dep)
                    out += f"\n{DELIMITER}\nMSG: {dep}\n" + expand(dep, depth + 1)
                return out

            result = expand(key, 0)
            self._full[key] = result
            return result


_DEFAULT: DefinitionLibrary | None = None


def definition(type_name: str) -> str:
    """Complete ros2msg definition of a type from this environment's prefixes (cached)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = DefinitionLibrary()
    return _DEFAULT.definition(type_name)
