"""How the rehearsal tests judge a bag against what was published (rehearsal_graph.bag_misses):
every heard sample is due, except, on a topic whose writer was killed, its newest COMMAND_DEPTH
(what DDS cannot promise once the writer is gone)."""

from __future__ import annotations

from ccr_common import topics
from rehearsal_graph import bag_misses

CMD = "ccr/tendon_command"
MID = "ccr/midpoint"


def test_every_heard_sample_of_a_live_writer_is_due() -> None:
    heard = {MID: set(range(20)), CMD: set(range(20))}
    recorded = {MID: set(range(19)), CMD: set(range(20))}
    assert bag_misses(heard, recorded) == {MID: {19}}


def test_a_killed_writer_may_leave_its_newest_samples_out_and_no_others() -> None:
    depth = topics.COMMAND_DEPTH
    n = 3 * depth
    heard = {CMD: set(range(n)), MID: set(range(n))}
    # the bag lost the killed writer's last `depth` samples: excused
    assert bag_misses(heard, {CMD: set(range(n - depth)), MID: set(range(n))}, [CMD]) == {}
    # one more is not, nor a hole further back, nor anything of a live writer's topic
    assert bag_misses(heard, {CMD: set(range(n - depth - 1)), MID: set(range(n))},
                      [CMD]) == {CMD: {n - depth - 1}}
    assert bag_misses(heard, {CMD: set(range(n)) - {3}, MID: set(range(n)) - {n - 1}},
                      [CMD]) == {CMD: {3}, MID: {n - 1}}


def test_what_only_the_bag_got_counts_as_published() -> None:
    """The peer missed the killed writer's last samples that the bag holds: the excused tail
    is the newest of everything published, not of what the peer heard."""
    depth = topics.COMMAND_DEPTH
    heard = {CMD: set(range(30))}
    recorded = {CMD: (set(range(30)) - {25}) | set(range(30, 30 + depth))}
    assert bag_misses(heard, recorded, [CMD]) == {CMD: {25}}
