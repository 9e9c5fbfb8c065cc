"""The GIL is released while C++ plans or simulates: another Python thread runs meanwhile, and two
threads planning at once finish sooner than the same plans one after the other. ctest runs this
file alone (RUN_SERIAL), so that the two cores are not shared with other tests."""
import os
import sys
import threading
import time

import pytest

import dbp
from conftest import ARC_ROI

if dbp.has_sim:
    import dbp.sim

PLANS = 8  # per thread and measurement


def plan_many(arc, count):
    for _ in range(count):
        assert dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI,
                        background=arc["background"]).ok


class Workers:
    """Two threads that plan on request. They live through every measurement and have planned
    once before the first, since a thread's first plan also pays for its scratch buffers."""

    def __init__(self, arc):
        self.arc = arc
        self.start = threading.Barrier(3)
        self.done = threading.Barrier(3)
        self.stop = False
        self.threads = [threading.Thread(target=self.run) for _ in range(2)]
        for t in self.threads:
            t.start()

    def run(self):
        plan_many(self.arc, 1)
        while True:
            self.start.wait()
            if self.stop:
                return
            plan_many(self.arc, PLANS)
            self.done.wait()

    def measure(self):
        self.start.wait()
        t0 = time.perf_counter()
        self.done.wait()
        return time.perf_counter() - t0

    def close(self):
        self.stop = True
        self.start.wait()
        for t in self.threads:
            t.join()


def progress_during(calls):
    """How far a spinning Python thread gets during each call of `calls` (made on this thread).
    With a switch interval of 100 s the interpreter never takes the GIL from this thread, so the
    spinner can only run while a call has released it (between two calls the spinner yields with
    sleep(0), and this thread waits for it)."""
    counter = [0]
    done = threading.Event()

    def spin():
        while not done.is_set():
            counter[0] += 1
            if counter[0] % 100 == 0:
                time.sleep(0)

    old = sys.getswitchinterval()
    sys.setswitchinterval(100.0)
    spinner = threading.Thread(target=spin)
    try:
        spinner.start()
        time.sleep(0.01)
        progress = []
        for call in calls:
            before = counter[0]
            call()
            progress.append(counter[0] - before)
    finally:
        done.set()
        spinner.join()
        sys.setswitchinterval(old)
    return progress


def test_the_gil_is_released_while_cpp_runs(arc):
    plan = lambda: dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI,  # noqa: E731
                            background=arc["background"])
    assert all(p > 0 for p in progress_during([plan] * 5))
    if dbp.has_sim:
        world = dbp.sim.World("table-20", seed=1)
        world.populate(1)
        assert all(p > 0 for p in progress_during([lambda: world.step(100), world.render]))
    # The measurement can fail: a long call that keeps the GIL (sampling two million DDI values)
    # lets the spinner make no progress at all.
    ddi = dbp.ddi(arc["depth"])
    hold = lambda: dbp.sample_profile(ddi, (320, 240), 0.0, 2e6)  # noqa: E731
    assert progress_during([hold] * 3) == [0, 0, 0]


def idle_cores(seconds=0.5):
    """Idle cores of the machine over `seconds` (/proc/stat), or None where it cannot be read."""
    def read():
        with open("/proc/stat") as f:
            fields = [float(v) for v in f.readline().split()[1:]]
        return sum(fields), fields[3] + fields[4]  # total, idle + iowait
    try:
        total0, idle0 = read()
        time.sleep(seconds)
        total1, idle1 = read()
    except OSError:
        return None
    return (os.cpu_count() or 1) * (idle1 - idle0) / max(total1 - total0, 1e-9)


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
def test_two_threads_plan_at_once(arc):
    idle = idle_cores()
    if idle is not None and idle < 1.8:
        pytest.skip(f"only {idle:.1f} of {os.cpu_count()} cores are idle: other processes "
                    "share the machine, a speed-up would not show")
    plan_many(arc, 1)
    workers = Workers(arc)
    ratios = []
    try:
        for _ in range(3):
            t0 = time.perf_counter()
            plan_many(arc, 2 * PLANS)
            sequential = time.perf_counter() - t0
            parallel = workers.measure()
            ratios.append(parallel / sequential)
    finally:
        workers.close()
    print(f"{2 * PLANS} plans, two threads / one thread wall time: "
          f"{', '.join(f'{r:.2f}' for r in ratios)}")
    # Holding the GIL would give about 1.0; a perfect overlap on two free cores gives 0.5.
    assert min(ratios) < 0.8, ratios


def test_results_of_concurrent_plans_are_the_same(arc):
    results = []

    def worker():
        results.append(dbp.plan(arc["depth"], arc["intrinsics"], roi=ARC_ROI,
                                background=arc["background"], top=3).grasps)

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    first = [(tuple(g.center_px), g.angle_deg, g.score) for g in results[0]]
    assert first and all([(tuple(g.center_px), g.angle_deg, g.score) for g in grasps] == first
                         for grasps in results[1:])
