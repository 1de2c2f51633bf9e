"""Real-time factor of the crane model: fast kernel vs. the paper-form reference.

Prints, for the full 13 s cycle of D1-F2-d20-F at 10 kHz on one core:
- first-run compile time of the numba kernel (fresh cache, in a subprocess),
- the fast model's real-time factor (simulated s per wall s; setup and
  equilibrium search excluded, decimation included) with the ahead-of-time
  kernels (crane_twin.model.kernels) and, as this run's baseline, with the
  same code through numba's JIT, and the same per CPU
  second of this process (the machine is shared: CPU time does not count the
  time other processes hold the core),
- the paper-form reference's real-time factor, measured on a short stretch
  and extrapolated (RK4 with the trace-form M, e and the support forces s;
  the reference does not include LuGre friction, which would only make it
  slower).

Run: .venv/bin/python benchmarks/bench_model.py [--reference-steps N]
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402

CASE = "D1-F2-d20-F"
CYCLE_S = 13.0

_COMPILE_SNIPPET = """
import time
t0 = time.perf_counter()
import numpy as np
from crane_twin.model import Simulator, load_parameters
sim = Simulator(load_parameters(), "D1-F2-d20-F")
pos = np.tile(sim.hold_positions(), (3, 1))
sim.advance(pos, np.zeros_like(pos))
print(time.perf_counter() - t0)
"""


def compile_time():
    """Wall time of import + first Simulator + first step with an empty numba cache [s]."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, CRANE_TWIN_KERNELS="jit")
        out = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env, check=True,
                             capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def fast_rtf(backend="aot"):
    """Real-time factor and stats of the 13 s cycle, kernels ahead of time (the default) or through the JIT."""
    import contextlib

    from crane_twin.model import kernels, load_parameters, simulate

    params = load_parameters()
    with kernels.forced_jit() if backend == "jit" else contextlib.nullcontext():
        if kernels.backend() != backend:
            return None, None
        simulate(params, CASE, duration_s=0.01)  # load the compiled kernel
        result = simulate(params, CASE, duration_s=CYCLE_S)
    return CYCLE_S / result.stats["wall_s"], result.stats


def node_block_us(backend, blocks=100, rounds=5):
    """Wall time per 40-step block of the simulator node's pipeline [us] (best of ``rounds``): the
    kernels' per-call costs (argument checks, unboxing) weigh most in these short blocks."""
    import contextlib
    import timeit

    from crane_twin.model import kernels, load_parameters
    from crane_twin.nodes.pipeline import TwinStream

    with kernels.forced_jit() if backend == "jit" else contextlib.nullcontext():
        stream = TwinStream(load_parameters(), CASE)
        stream.advance(40)
        return min(timeit.repeat(lambda: stream.advance(40), number=blocks, repeat=rounds)) / blocks * 1e6


def reference_rtf(steps):
    from crane_twin.model import Simulator, load_parameters
    from crane_twin.model.reference import ReferenceModel

    sim = Simulator(load_parameters(), CASE)
    ref = ReferenceModel(sim.arrays)
    interp = sim.trajectory.interpolator()
    h = 1e-4
    # a stretch inside the slew (t = 4 s), where all coordinates move
    t0 = 40_000 * 100_000
    q, qd = sim.q, sim.qd
    t_cpu = time.process_time()
    for k in range(steps):
        t = t0 + k * 100_000 + np.array([0, 50_000, 100_000], dtype=np.int64)
        pos, vel = interp.sample(t)
        k1 = ref.accelerations(q, qd, pos[0], vel[0])
        k2 = ref.accelerations(q + h / 2 * qd, qd + h / 2 * k1, pos[1], vel[1])
        k3 = ref.accelerations(q + h / 2 * (qd + h / 2 * k1), qd + h / 2 * k2, pos[1], vel[1])
        k4 = ref.accelerations(q + h * (qd + h / 2 * k2), qd + h * k3, pos[2], vel[2])
        q = q + h / 6 * (qd + 2 * (qd + h / 2 * k1) + 2 * (qd + h / 2 * k2) + (qd + h * k3))
        qd = qd + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    cpu = time.process_time() - t_cpu
    return steps * h / cpu, cpu / steps


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference-steps", type=int, default=20, help="RK4 steps of the reference to time (default 20)")
    parser.add_argument("--rounds", type=int, default=2, help="alternating rounds of JIT and ahead-of-time runs")
    parser.add_argument("--no-compile", action="store_true", help="skip the fresh-cache compile measurement")
    args = parser.parse_args()
    print(f"crane model benchmark: {CASE}, {CYCLE_S:g} s cycle at 10 kHz, one core")
    if not args.no_compile:
        print(f"  first-run compile (fresh numba cache): {compile_time():8.1f} s")
    steps = int(round(CYCLE_S * 1e4))
    # Alternating rounds, best of each (the host's speed drifts within a run too).
    runs = {"jit": [], "aot": []}
    for _ in range(args.rounds):
        for backend in runs:
            runs[backend].append(fast_rtf(backend))
    best = {b: max(r, key=lambda x: -1 if x[0] is None else x[0]) for b, r in runs.items()}
    jit_rtf, jit_stats = best["jit"]
    rtf, stats = best["aot"]
    if rtf is None:
        print("  (no ahead-of-time kernels: python -m crane_twin.model.precompile builds them; JIT figures only)")
        rtf, stats = jit_rtf, jit_stats
    else:
        print(f"  JIT kernel:      real-time factor {jit_rtf:8.2f} wall, {jit_stats['real_time_factor_cpu']:.2f} CPU   "
              f"(the same code through numba's JIT, this run's baseline; best of {args.rounds})")
    print(f"  fast kernel:     real-time factor {rtf:8.2f} wall, {stats['real_time_factor_cpu']:.2f} CPU   "
          f"({stats['wall_s']:.2f} s wall, {stats['cpu_s']:.2f} s CPU, {stats['cpu_s'] / steps * 1e6:.1f} us CPU/step)")
    if stats is not jit_stats:
        print(f"  ahead of time / JIT (CPU): {stats['real_time_factor_cpu'] / jit_stats['real_time_factor_cpu']:.3f}x")
        blocks = {"jit": [], "aot": []}
        for _ in range(args.rounds):
            for backend in blocks:
                blocks[backend].append(node_block_us(backend))
        jit_us, aot_us = min(blocks["jit"]), min(blocks["aot"])
        print(f"  node's 40-step blocks: ahead of time {aot_us:.0f} us, JIT {jit_us:.0f} us per block "
              f"(best of {args.rounds} alternating rounds), ratio {aot_us / jit_us:.3f}")
    ref_rtf, per_step = reference_rtf(args.reference_steps)
    print(f"  paper-form ref.: real-time factor {ref_rtf:8.5f} CPU  ({per_step * 1e3:.1f} ms CPU/step over {args.reference_steps} steps, "
          f"extrapolated: {CYCLE_S / ref_rtf / 3600:.1f} h for the cycle; friction not included)")
    print(f"  speed-up fast / reference (CPU): {stats['real_time_factor_cpu'] / ref_rtf:,.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
