"""Sweep throughput against one ``simulate`` at a time, in the same run.

N variants of D1-F2-d20-F (the seat's vertical damping, N values), each the
full 14 s run:

- baseline: ``simulate(params, case)`` of each variant's parameters, one
  after the other in this process (the compiled kernel loaded beforehand),
  nothing else: what ``crane-twin simulate`` integrates;
- ``crane-twin simulate`` one at a time: the same variants as parameter
  files, one ``crane-twin simulate`` process each, as a designer would run
  them without ``sweep`` (each pays the process start-up);
- ``sweep --jobs 1``: the design layer's run in this process (variant
  resolution, simulate, comfort report, seat travel / drive / friction
  figures, the atomic store rewrite per row): its overhead over the baseline;
- interleaved: per variant, ``simulate`` and the sweep's ``evaluate_variant``
  one after the other, CPU time of each summed: the per-run overhead of the
  sweep's record with both under the same load (a shared machine's load
  drifts between the sequential measurements above);
- ``sweep --jobs 2``: the same through ``LocalExecutor(2)``, the worker
  processes' start-up (imports, loading the kernel) included.

Variant-cases per second of each, the ratio --jobs 2 / baseline (and / the
``crane-twin simulate`` processes) (issue 9
asks >= 1.8) and the overhead of --jobs 1 (<= 10 %). Wall time on a shared
machine counts other processes' use of the cores: the load average is
printed beside it, and the CPU time of the in-process runs.

Run: .venv/bin/python benchmarks/bench_sweep.py [--variants N] [--duration S]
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

CASE = "D1-F2-d20-F"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=6)
    parser.add_argument("--duration", type=float, default=14.0)
    parser.add_argument("--no-cli", action="store_true", help="skip the crane-twin simulate processes")
    args = parser.parse_args(argv)

    from crane_twin.design.record import TIMING_COLUMNS, evaluate_variant
    from crane_twin.design.store import ResultStore
    from crane_twin.design.sweep import plan_sweep, run_sweep, sweep_executor
    from crane_twin.design.variants import parse_vary, resolve_variant
    from crane_twin.model.parameters import load_parameters
    from crane_twin.model.simulator import simulate

    params = load_parameters()
    n = args.variants
    axis = parse_vary(f"seat.support_damping[2]=60:480:{n}")
    plan = plan_sweep(params, [axis], [CASE], duration_s=args.duration)
    print(f"{n} variants of {CASE}, {args.duration:g} s each; load average {os.getloadavg()[0]:.2f} at the start")

    simulate(params, CASE, duration_s=0.01)  # load the compiled kernel (the workers pay theirs below)
    import crane_twin.comfort  # noqa: F401  (once per process; no scipy since its 1 kHz designs ship)
    variants = [resolve_variant(params, v) for v in plan.variants]
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for p in variants:
        simulate(p, CASE, duration_s=args.duration)
    base_wall, base_cpu = time.perf_counter() - wall0, time.process_time() - cpu0

    inter_sim = inter_rec = 0.0
    for task, p in zip(plan.tasks, variants):
        cpu0 = time.process_time()
        simulate(p, CASE, duration_s=args.duration)
        cpu1 = time.process_time()
        evaluate_variant(task)
        inter_sim, inter_rec = inter_sim + cpu1 - cpu0, inter_rec + time.process_time() - cpu1

    with tempfile.TemporaryDirectory() as tmp:
        cli_wall = None
        if not args.no_cli:
            import yaml

            wall0 = time.perf_counter()
            for i, p in enumerate(variants):
                config = f"{tmp}/v{i}.yaml"
                with open(config, "w") as f:
                    yaml.safe_dump(p.to_dict(), f)
                subprocess.run([sys.executable, "-c", "import sys; from crane_twin.cli import main; sys.exit(main())",
                                "simulate", CASE, "--config", config, "--out", f"{tmp}/sim{i}", "--duration",
                                repr(args.duration), "--quiet"], check=True)
            cli_wall = time.perf_counter() - wall0
        wall0, cpu0 = time.perf_counter(), time.process_time()
        counts1 = run_sweep(plan, ResultStore(f"{tmp}/one"), None)
        one_wall, one_cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        first = []
        wall0 = time.perf_counter()
        with sweep_executor(2) as executor:
            counts2 = run_sweep(plan, ResultStore(f"{tmp}/two"), executor,
                                lambda row: first.append(time.perf_counter() - wall0))
        two_wall = time.perf_counter() - wall0
        rows1, rows2 = ResultStore(f"{tmp}/one").rows, ResultStore(f"{tmp}/two").rows
    assert counts1.ok == counts2.ok == n, (counts1, counts2)
    same = all({k: v for k, v in rows1[key].items() if k not in TIMING_COLUMNS}
               == {k: v for k, v in rows2[key].items() if k not in TIMING_COLUMNS} for key in rows1)
    worker_cpu = sum(r["cpu_s"] for r in rows2.values())
    cpu1 = [r["cpu_s"] for r in rows1.values()]  # completion order: the first pays the one-time loads

    rate = {name: n / wall for name, wall in (("base", base_wall), ("one", one_wall), ("two", two_wall))}
    print(f"baseline, simulate one at a time: {base_wall:7.2f} s wall ({base_cpu:.2f} s CPU), "
          f"{rate['base']:.3f} variant-cases/s")
    if cli_wall is not None:
        print(f"crane-twin simulate processes:    {cli_wall:7.2f} s wall, {n / cli_wall:.3f} variant-cases/s")
    print(f"sweep --jobs 1 (in-process):      {one_wall:7.2f} s wall ({one_cpu:.2f} s CPU), "
          f"{rate['one']:.3f} variant-cases/s; overhead {100 * (base_wall and one_wall / base_wall - 1):+.1f} % wall, "
          f"{100 * (one_cpu / base_cpu - 1):+.1f} % CPU")
    print(f"sweep --jobs 2 (LocalExecutor):   {two_wall:7.2f} s wall, {rate['two']:.3f} variant-cases/s, "
          f"first row after {first[0]:.2f} s (worker start-up); ratio to baseline {rate['two'] / rate['base']:.2f}x"
          + (f", to the simulate processes {cli_wall / two_wall:.2f}x" if cli_wall else ""))
    print(f"CPU per variant-case: simulate {base_cpu / n:.3f} s, sweep --jobs 1 {one_cpu / n:.3f} s "
          f"({100 * (one_cpu / base_cpu - 1):+.1f} %), in the --jobs 2 workers {worker_cpu / n:.3f} s "
          f"({100 * (worker_cpu / base_cpu - 1):+.1f} %; worker start-up not included)")
    print(f"interleaved, CPU per variant-case: simulate {inter_sim / n:.3f} s, evaluate_variant {inter_rec / n:.3f} s "
          f"({100 * (inter_rec / inter_sim - 1):+.1f} %)")
    if n > 1:
        later = sorted(cpu1[1:])[len(cpu1[1:]) // 2]
        print(f"sweep --jobs 1 rows: the first {cpu1[0]:.3f} s CPU (loads the comfort filters and kinematics "
              f"once), the others' median {later:.3f} s ({100 * (later / (base_cpu / n) - 1):+.1f} % of simulate's)")
    print(f"rows of --jobs 1 and --jobs 2 identical: {same}; load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
