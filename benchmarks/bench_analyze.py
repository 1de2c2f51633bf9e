"""``crane-twin analyze`` end to end: 4 sensor_msgs/Imu topics at 1 kHz.

Times ``analyze_bag`` (open the bag, read and decode all four topics, time
base, regularise, weight and compute every index of every location and axis;
plots excluded) on one core, best of 3, and prints messages/s with the bag
size. Target (issue 5): at least 200 000 messages/s.

``python benchmarks/bench_analyze.py [--duration S]``
"""
import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

# One core: pin the process and keep BLAS single-threaded.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

import numpy as np  # noqa: E402

from crane_twin.bag import BagWriter  # noqa: E402
from crane_twin.report.analysis import analyze_bag  # noqa: E402

RATE_HZ = 1000
LOCATIONS = ("seat_mount", "seat", "backrest", "feet")
IMU = "sensor_msgs/msg/Imu"


def write_bag(path, duration_s):
    """Our recorder's layout: /crane/<location>/imu, seeded noise plus two tones.

    The messages are the simulator node's own (``crane_twin.nodes.convert.ImuFiller``,
    serialized by rclpy), stamped as it stamps them (first sample at one period).
    """
    from rclpy.serialization import serialize_message

    from crane_twin.nodes.convert import ImuFiller

    n = int(RATE_HZ * duration_s)
    t = np.arange(1, n + 1) / RATE_HZ
    rng = np.random.default_rng(3)
    with BagWriter(path, {"case": "bench"}) as writer:
        topics = [f"/crane/{loc}/imu" for loc in LOCATIONS]
        fillers = {topic: ImuFiller(f"crane/{topic.split('/')[2]}", 0.0, 0.0, 0.0) for topic in topics}
        for topic in topics:
            writer.add_topic(topic, IMU)
        acc = {topic: (0.3 * rng.normal(size=(n, 3)) + np.sin(2 * np.pi * np.outer(t, (1.3, 2.1, 4.7)))).tolist()
               for topic in topics}
        for k in range(n):
            ns = int(round(t[k] * 1e9))
            for topic in topics:
                msg = fillers[topic].fill(ns, acc[topic][k], (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
                writer.write(topic, serialize_message(msg), ns + 1000)
    return n * len(LOCATIONS)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="recorded seconds (default 60)")
    args = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="bench_analyze_"))
    try:
        bag = work / "bench"
        messages = write_bag(bag / "bench.mcap", args.duration)
        size = sum(p.stat().st_size for p in bag.iterdir())
        # Importing the comfort layer is process start-up, not analysis: measured
        # apart, in this fresh process, before the runs (it imported scipy.signal,
        # ~0.9 s, until the 1 kHz weighting designs shipped with the package).
        t0 = time.perf_counter()
        import crane_twin.comfort.evaluator  # noqa: F401
        t_import = time.perf_counter() - t0
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            analysis = analyze_bag(bag, keep_weighted=False)
            times.append(time.perf_counter() - t0)
        assert set(analysis.report["locations"]) == set(LOCATIONS) and not analysis.warnings, analysis.warnings
        best = min(times)
        rate = messages / best
        print(f"bag: {messages} messages (4 Imu topics x {RATE_HZ} Hz x {args.duration:g} s), "
              f"{size / 2**20:.2f} MiB on disk ({size / messages:.0f} B/message)")
        print(f"analyze (read + decode + all indices, no plots), 1 core: best {best:.3f} s of "
              f"{', '.join(f'{x:.3f}' for x in times)}")
        print(f"throughput: {rate:,.0f} messages/s (target >= 200,000: {'met' if rate >= 200_000 else 'NOT met'}); "
              f"first run in this process {messages / times[0]:,.0f} messages/s (one-time filter design "
              f"and caches included)")
        print(f"start-up: importing the comfort layer {t_import:.2f} s, once per process")
        print(f"SV_RMS {analysis.report['sv_rms']:.3f} m/s² (sanity)")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
