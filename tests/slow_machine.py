"""Each test's time on a slower machine, estimated from this run (a pytest plugin).

A test's wall time is its CPU time (this process's threads, and its child processes
reaped during it) plus its waits (timers, discovery, sleeps). On a machine whose CPU is
``k`` times slower the CPU part takes ``k`` times as long and the waits do not change:
``wall + (k - 1) * cpu``. Where a test's processes compute at once on two cores, and the
slower machine has as many, this counts their CPU twice over the same wall time and is
high; on a machine with fewer cores (or a CPU quota) that work queues, and the estimate
can be low: ``wall + k * cpu`` bounds it there. The CPU of a descendant that is not
reaped during the test (a daemon it starts) is not counted.

``--slow-factor K`` (default 0: off) prints the tests whose estimate is largest, after
the run; ``--slow-limit S`` (default 20 s) marks those over it. The factor of the slow
machine the suite is held to: its ``python3 -c "for i in range(10**7): pass"`` time over
this one's.
"""

import resource
import time

import pytest

#: How many of the largest estimates are printed.
SHOWN = 15


def pytest_addoption(parser):
    group = parser.getgroup("slow machine")
    group.addoption("--slow-factor", type=float, default=0.0,
                    help="estimate each test's time on a machine this many times slower "
                         "(CPU), and print the largest")
    group.addoption("--slow-limit", type=float, default=20.0,
                    help="the estimate a test must stay under, s (default 20)")


def _cpu() -> float:
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item):
    if not item.config.getoption("slow_factor"):
        return (yield)
    wall0, cpu0 = time.perf_counter(), _cpu()
    try:
        return (yield)
    finally:
        item.config.stash.setdefault(_TIMES, []).append(
            (item.nodeid, time.perf_counter() - wall0, _cpu() - cpu0))


_TIMES = pytest.StashKey[list]()


def estimate(wall: float, cpu: float, factor: float) -> float:
    """A test's time (s) on a machine ``factor`` times slower: its waits as here, its CPU
    ``factor`` times longer."""
    return wall + (factor - 1.0) * cpu


def pytest_terminal_summary(terminalreporter, config):
    factor = config.getoption("slow_factor")
    if not factor:
        return
    limit = config.getoption("slow_limit")
    rows = sorted(((estimate(wall, cpu, factor), wall, cpu, nodeid)
                   for nodeid, wall, cpu in config.stash.get(_TIMES, [])), reverse=True)
    over = sum(1 for row in rows if row[0] > limit)
    terminalreporter.section(f"estimated on a machine {factor:g}x slower (CPU)")
    terminalreporter.write_line(f"{over} tests over {limit:g} s; the largest (estimate, wall, "
                                "CPU; setup, call and teardown):")
    for guess, wall, cpu, nodeid in rows[:SHOWN]:
        mark = "  OVER" if guess > limit else ""
        terminalreporter.write_line(f"{guess:6.1f} s {wall:6.2f} s {cpu:6.2f} s  {nodeid}{mark}")
