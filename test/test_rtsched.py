"""crane_twin.nodes.rtsched: a process's threads listed by name, and raised to SCHED_FIFO."""
import os
import subprocess
import sys
import threading

import pytest

from crane_twin.nodes.rtsched import process_threads, raise_threads

#: In a process of its own (the test process's threads stay as they are): a second thread
#: raised to SCHED_FIFO 3, the calling one skipped; then nothing left to raise.
_RAISE = r"""
import os, threading
from crane_twin.nodes.rtsched import raise_threads
parked = threading.Event()
worker = threading.Thread(target=parked.wait, daemon=True)
worker.start()
me = threading.get_native_id()
raised, refused = raise_threads(3, skip={me})
policy = os.sched_getscheduler(worker.native_id), os.sched_getparam(worker.native_id).sched_priority
print(len(raised), refused, policy == (os.SCHED_FIFO, 3), os.sched_getscheduler(me) == os.SCHED_OTHER)
print(raise_threads(3, skip={me}))
parked.set()
"""


def test_threads_are_listed_with_their_kernel_names():
    parked = threading.Event()
    worker = threading.Thread(target=parked.wait, daemon=True)
    worker.start()
    try:
        threads = dict(process_threads())
        assert threading.get_native_id() in threads and worker.native_id in threads
        assert all(isinstance(name, str) and name for name in threads.values())
    finally:
        parked.set()
        worker.join()


def test_only_the_named_threads_are_raised():
    assert raise_threads(1, prefixes=("no-thread-is-called-this",)) == ([], [])


@pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="Linux scheduling")
def test_the_other_threads_go_to_sched_fifo_and_a_raised_thread_is_left_alone():
    result = subprocess.run([sys.executable, "-c", _RAISE], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    first, second = result.stdout.splitlines()
    count, *rest = first.split(" ", 1)
    if "Operation not permitted" in rest[0]:
        pytest.skip("SCHED_FIFO refused here (no CAP_SYS_NICE): the refusal is reported, as it should be")
    assert int(count) >= 1 and rest[0] == "[] True True", first
    assert second == "([], [])"  # already real-time: not raised twice


def test_cpu_affinity_is_any_or_distinct_cpus_of_this_process():
    from crane_twin.errors import ConfigError
    from crane_twin.nodes.rtsched import allowed_cpus, check_cpu_affinity
    allowed = allowed_cpus()
    check_cpu_affinity("cpu_affinity", [-1])
    check_cpu_affinity("cpu_affinity", allowed[-1:])
    for bad in ([], [allowed[0], allowed[0]], [max(allowed) + 1], [-1, allowed[0]], [-2]):
        with pytest.raises(ConfigError, match=rf"give distinct CPUs from \[{', '.join(map(str, allowed))}\]"):
            check_cpu_affinity("cpu_affinity", bad)


_PIN = r"""
import os, threading
from crane_twin.nodes.rtsched import allowed_cpus, pin_threads
parked = threading.Event()
worker = threading.Thread(target=parked.wait, daemon=True)
worker.start()
cpu = allowed_cpus()[-1]
print(pin_threads([cpu]), os.sched_getaffinity(worker.native_id) == {cpu}, os.sched_getaffinity(0) == {cpu})
parked.set()
"""


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="Linux affinity")
def test_every_thread_of_the_process_is_pinned():
    result = subprocess.run([sys.executable, "-c", _PIN], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stdout.strip() == "[] True True", result.stdout + result.stderr
