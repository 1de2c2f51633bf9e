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


_STAT_TEXT = """cpu  300 0 100 600 0 0 0 0 0 0
cpu0 250 0 50 100 0 0 0 0 0 0
cpu1 50 0 50 500 0 0 0 900 0 0
intr 12345
ctxt 678
"""


def test_cpu_times_reads_busy_and_total_ticks_per_cpu(tmp_path):
    from crane_twin.nodes.rtsched import cpu_times
    stat = tmp_path / "stat"
    stat.write_text(_STAT_TEXT)
    assert cpu_times(stat) == {0: (300, 400), 1: (100, 600)}  # CPU 1's 900 ticks of steal in neither
    assert cpu_times(tmp_path / "absent") is None
    stat.write_text("cpu0 1 2\n")  # a truncated line: no figures rather than wrong ones
    assert cpu_times(stat) is None


def test_busy_shares_are_the_busy_ticks_over_all_ticks_between_two_readings():
    from crane_twin.nodes.rtsched import cpu_busy_shares
    before = {0: (100, 1000), 1: (500, 1000), 2: (7, 70)}
    after = {0: (190, 1100), 1: (510, 1100), 2: (7, 70)}  # CPU 2: no tick in between (offline)
    assert cpu_busy_shares(before, after) == {0: 0.9, 1: 0.1}


@pytest.mark.parametrize("shares, allowed, chosen", [
    ({0: 0.02, 1: 1.0}, [0, 1], 1),           # a busy loop on CPU 1
    ({0: 0.97, 1: 0.30}, [0, 1], 0),
    ({0: 0.85, 1: 0.55}, [0, 1], None),       # the other one is not free enough
    ({0: 0.60, 1: 0.10}, [0, 1], None),       # none is taken by a CPU-bound process
    ({0: 1.0, 1: 1.0}, [0, 1], None),         # all busy: nothing gained
    ({0: 0.05, 1: 1.0, 2: 0.9, 3: 0.1}, [0, 1, 2, 3], 1),
    ({0: 0.05, 1: 1.0}, [0], None),           # the busy CPU is not this process's
    ({0: 1.0}, [0], None),                    # one CPU: nothing to choose
    ({0: 1.0, 1: 1.0, 2: 0.0}, [0, 1, 2], 0),  # a tie: the lower CPU
    ({0: 1.0, 1: 0.0, 2: 0.0}, [1, 2, 3], None),  # lxcfs numbers a cpuset's CPUs from 0: no guess
])
def test_a_cpu_is_chosen_only_when_one_is_taken_and_another_is_free(shares, allowed, chosen):
    from crane_twin.nodes.rtsched import busy_cpu
    assert busy_cpu(shares, allowed) == chosen


@pytest.mark.skipif(not (hasattr(os, "sched_setaffinity") and len(os.sched_getaffinity(0)) >= 2),
                    reason="Linux affinity, two CPUs")
def test_a_busy_loop_pinned_to_a_cpu_is_found_there():
    import time

    from crane_twin.nodes.rtsched import busy_cpu, cpu_busy_shares, cpu_times
    cpu = max(os.sched_getaffinity(0))
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        os.sched_setaffinity(hog.pid, {cpu})  # not preexec_fn: pytest's workers have threads
        time.sleep(0.3)  # the interpreter's start-up done
        before = cpu_times()
        time.sleep(0.3)
        shares = cpu_busy_shares(before, cpu_times())
    finally:
        hog.kill()
        hog.wait()
    assert shares[cpu] >= 0.8, shares
    # The other CPUs are free unless this machine is loaded otherwise (another pytest worker).
    if min(share for c, share in shares.items() if c != cpu) <= 0.5:
        assert busy_cpu(shares, os.sched_getaffinity(0)) == cpu
