"""ros2msg schema texts: the type's own .msg file, then each dependency once after its delimiter."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from mcap_ros2._dynamic import generate_dynamic

from ccr_bringup import msgdefs

DELIM = "=" * 80


def blocks(text: str) -> dict[str, str]:
    """Dependency name -> its text, from the 'MSG: name' blocks of a ros2msg definition."""
    parts = text.split(f"\n{DELIM}\nMSG: ")
    out = {}
    for part in parts[1:]:
        name, _, body = part.partition("\n")
        assert name not in out, f"{name} appears twice"
        out[name] = body
    return out


def test_plant_state_definition_has_every_dependency_block() -> None:
    text = msgdefs.definition("ccr_msgs/msg/PlantState")
    own = msgdefs.find_definition_file("ccr_msgs/msg/PlantState").read_text()
    assert text.startswith(own)
    deps = blocks(text)
    assert set(deps) == {"std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Point"}
    assert re.search(r"^int32 sec$", deps["builtin_interfaces/Time"], re.M)
    assert re.search(r"^float64 z$", deps["geometry_msgs/Point"], re.M)
    assert text.count(DELIM) == 3
    # a short name (no package) refers to the message's own package
    assert "std_msgs/Header header" in own


def test_point_stamped_resolves_a_same_package_type() -> None:
    text = msgdefs.definition("geometry_msgs/PointStamped")  # short spelling accepted
    assert "\nPoint point" in text  # the field as written in the .msg file
    deps = blocks(text)
    assert list(deps) == ["geometry_msgs/Point", "std_msgs/Header", "builtin_interfaces/Time"]
    assert text is msgdefs.definition("geometry_msgs/msg/PointStamped")  # cached


def test_definition_parses_with_mcap_ros2() -> None:
    for name in ("ccr_msgs/msg/MarkerArray", "diagnostic_msgs/msg/DiagnosticArray",
                 "sensor_msgs/msg/JointState", "geometry_msgs/msg/PoseArray"):
        decoders = generate_dynamic(name, msgdefs.definition(name))
        assert name in decoders


def test_field_types_skip_constants_primitives_and_comments() -> None:
    text = ("# geometry_msgs/Fake comment\nuint8 OK=0\nstring NAME = \"a b\"\n"
            "float64[3] v\nstring<=10 s\nint32[<=5] b\nPoint[] pts  # trailing\n"
            "std_msgs/Header header\nbuiltin_interfaces/msg/Time t\nHeader h\n")
    assert msgdefs.field_types(text, "pkg") == [
        "pkg/Point", "std_msgs/Header", "builtin_interfaces/Time"]


def test_missing_definition_names_the_type(tmp_path: Path) -> None:
    lib = msgdefs.DefinitionLibrary([tmp_path])
    with pytest.raises(msgdefs.DefinitionNotFoundError, match="nope_msgs/msg/Thing"):
        lib.definition("nope_msgs/msg/Thing")
    with pytest.raises(ValueError, match="not a ROS type name"):
        msgdefs.split_type("just_a_name")


def test_prefixes_from_ament_prefix_path(tmp_path: Path, monkeypatch) -> None:
    share = tmp_path / "share" / "my_msgs" / "msg"
    share.mkdir(parents=True)
    (share / "A.msg").write_text("B b\nint32 x\n")
    (share / "B.msg").write_text("float32 y\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert msgdefs.search_prefixes()[0] == tmp_path
    text = msgdefs.DefinitionLibrary().definition("my_msgs/msg/A")
    assert text == f"B b\nint32 x\n\n{DELIM}\nMSG: my_msgs/B\nfloat32 y\n"
