"""Topic names: relative graph topics, global /clock and /diagnostics, namespaces, and the
lookups that keep bags of any namespace readable."""

from __future__ import annotations

import pytest

from ccr_common import topics

GLOBAL = {"CLOCK", "DIAGNOSTICS"}
#: every topic name the module defines (its upper-case strings but the root), added ones too
GRAPH_TOPICS = [v for k, v in vars(topics).items()
                if k.isupper() and isinstance(v, str) and k not in GLOBAL | {"GRAPH_ROOT"}]


def test_graph_topics_are_relative_and_the_conventional_ones_global() -> None:
    assert {topics.MIDPOINT, topics.TENDON_COMMAND, topics.MARKERS} <= set(GRAPH_TOPICS)
    for name in GRAPH_TOPICS:
        assert not name.startswith("/") and name.split("/")[0] == topics.GRAPH_ROOT, name
        assert topics.GRAPH_ROOT not in name.split("/")[1:], name  # graph_name's premise
    assert topics.CLOCK == "/clock" and topics.DIAGNOSTICS == "/diagnostics"
    assert topics.resolve(topics.MIDPOINT) == "/ccr/midpoint"  # no namespace: as ever
    assert topics.resolve(topics.MIDPOINT, "/rig2") == "/rig2/ccr/midpoint"
    assert topics.resolve(topics.CLOCK, "/rig2") == "/clock"


@pytest.mark.parametrize(("given", "want"), [
    ("", "/"), ("/", "/"), ("rig2", "/rig2"), ("/rig2/", "/rig2"), ("/lab/_rig2", "/lab/_rig2")])
def test_namespaces_normalize(given: str, want: str) -> None:
    assert topics.normalize_namespace(given) == want


@pytest.mark.parametrize("bad", ["/2rig", "/rig-2", "/a//b", "/ri g", "/rïg"])
def test_bad_namespaces_are_refused_by_name(bad: str) -> None:
    with pytest.raises(ValueError, match=f"namespace {bad!r}: expected"):
        topics.normalize_namespace(bad)


def test_recorded_topics_are_found_by_relative_name_in_any_namespace() -> None:
    plain = {"/ccr/midpoint", "/clock", "/diagnostics"}
    assert topics.find_recorded(plain, topics.MIDPOINT) == "/ccr/midpoint"
    spaced = {"/rig2/ccr/midpoint", "/rig2/clock", "/diagnostics"}
    assert topics.find_recorded(spaced, topics.MIDPOINT) == "/rig2/ccr/midpoint"
    assert topics.find_recorded(spaced, topics.PLANT_STATE) is None
    assert topics.find_recorded(spaced, "/diagnostics") == "/diagnostics"
    assert topics.find_recorded({"/xccr/midpoint"}, topics.MIDPOINT) is None  # whole parts
    with pytest.raises(ValueError, match="several namespaces.*/a/ccr/midpoint, /b/ccr/mid"):
        topics.find_recorded({"/a/ccr/midpoint", "/b/ccr/midpoint"}, topics.MIDPOINT)


@pytest.mark.parametrize(("recorded", "want"), [
    ("/ccr/midpoint", "ccr/midpoint"), ("/rig2/ccr/vicon/markers", "ccr/vicon/markers"),
    ("/ccr/ccr/midpoint", "ccr/midpoint"),  # a namespace called ccr
    ("/clock", "/clock"), ("/rig2/clock", "/clock"), ("/diagnostics", "/diagnostics"),
    ("/other/topic", "/other/topic")])
def test_graph_name_puts_a_recorded_topic_back_in_the_graph(recorded: str, want: str) -> None:
    assert topics.graph_name(recorded) == want
