"""Two separate processes exchange ccr_msgs/TendonCommand over DDS (this run's domain)."""

from __future__ import annotations

import os
import re
import uuid
from pathlib import Path

from ros_helpers import DOMAIN_ID_RANGES, group_alive, python_script

NODES = Path(__file__).resolve().parent / "nodes"


def test_tendon_command_between_processes(spawn, ros_domain_id: int) -> None:
    count = 20
    # A per-test topic as well: two runs that drew the same domain id still cannot mix.
    topic = f"/ccr_test_{uuid.uuid4().hex[:12]}/tendon_command"
    listener = spawn(
        python_script(NODES / "tendon_listener.py", "--count", str(count), "--max-seconds", "40",
                      "--topic", topic),
        name="listener",
    )
    # Same topic, another domain: must hear nothing (the per-run isolation works).
    other = next(i for r in DOMAIN_ID_RANGES for i in r if i != ros_domain_id)
    outsider = spawn(
        python_script(NODES / "tendon_listener.py", "--count", "1", "--max-seconds", "4",
                      "--topic", topic),
        name="outsider",
        extra_env={"ROS_DOMAIN_ID": str(other)},
    )
    talker = spawn(
        python_script(NODES / "tendon_talker.py", "--rate", "50", "--max-seconds", "45",
                      "--topic", topic),
        name="talker",
    )
    assert listener.pgid != os.getpgid(0) and talker.pgid != os.getpgid(0)
    assert listener.wait_for_output(r"READY domain=(\d+)", timeout=20).group(1) == str(
        ros_domain_id
    )

    rc = listener.wait(timeout=45)
    out = listener.output()
    assert rc == 0, out
    got = [int(k) for k in re.findall(r"^GOT (\d+) ", out, re.MULTILINE)]
    assert len(got) == count, out
    # reliable QoS, one publisher: consecutive numbers, in order, none lost after the first
    assert got == list(range(got[0], got[0] + count)), got
    k = got[-1]
    assert f"GOT {k} tension={[0.5 * k, -float(k), 20.0]}" in out

    # the talker was still running (bounded by its own --max-seconds); stop its group
    assert talker.returncode is None, talker.output()
    talker.kill()
    assert talker.returncode is not None
    assert not group_alive(talker.pgid) and not group_alive(listener.pgid)
    assert "TALKER SENT" in talker.output()  # shut down cleanly on SIGINT

    assert outsider.wait(timeout=20) == 2, outsider.output()
    assert "received=0" in outsider.output()
