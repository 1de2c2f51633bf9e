"""Start-up of a fresh ``crane-twin simulate`` process: what it spends before it integrates.

Every figure is a fresh interpreter, timed from the parent's spawn
(``time.time()`` on both sides) and, inside the child, by phase:

- ``imports``: ``crane_twin.cli.simulate`` and the model (numpy, the compiled core);
- ``parameters``: ``load_parameters()`` (YAML, validation);
- ``simulator``: ``Simulator(params, case)``: the static equilibrium (a Newton
  solve of ~1500 evaluations, or the per-user cache's entry);
- ``first block``: one 1 ms block through ``simulate``'s pieces (setpoints,
  the RK4 block, the anti-alias decimators and their designs).

Three states of the start-up cache (:mod:`crane_twin.model.diskcache`):
"warm" finds the equilibrium (a rerun); "new user" has an empty per-user
cache (the first process of a new parameter file or case); "no cache" runs
with ``CRANE_TWIN_CACHE_DIR=off``. The anti-alias designs of a run ship with
the package, and so do the comfort weightings at 1 kHz that simulate's
report.json evaluates (crane_twin/comfort/weighting_designs.json, run by the
core's SOS kernel), so no state imports scipy (~1.0 s of a fresh process).

The target (issue 16): the whole ``crane-twin simulate D1-F2-d20-F --duration
0.01 --out DIR`` process <= 0.6 s and <= 4x a bare ``python -c "import numpy,
yaml"``, both printed here from the same run. With ``--base DIR`` (a checkout
of an earlier commit, run with its own PYTHONPATH) the same whole process of
that checkout is timed beside it. Every child starts in an empty folder,
so the one started for ``--base`` imports that checkout even when this
script is run from inside another.

    python benchmarks/bench_startup.py [--repeat 5] [--base /work/wt/core-base]
"""
import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHILD = r"""
import json, sys, time
marks = []
def mark(name):
    marks.append((name, time.time(), time.process_time()))
import crane_twin.cli.simulate
from crane_twin.model.simulator import Simulator, DT_NS
from crane_twin.model.parameters import load_parameters
mark("imports")
params = load_parameters()
mark("parameters")
sim = Simulator(params, "D1-F2-d20-F")
mark("simulator")
import numpy as np
from crane_twin.model.decimation import Decimator
interp = sim.trajectory.interpolator()
pos, vel = interp.sample((DT_NS // 2) * np.arange(21, dtype=np.int64))
block = sim.advance(pos, vel)
Decimator(10, 24).process(np.concatenate([block.acceleration[l] for l in sim.locations] * 2, axis=1))
Decimator(100, 99).process(np.zeros((10, 99)))
mark("first block")
print(json.dumps({"marks": marks, "modules": [m for m in ("scipy", "scipy.signal", "numba") if m in sys.modules]}))
"""
STATES = ("no cache", "new user", "warm")
SIMULATE = "import sys; from crane_twin.cli import main; sys.exit(main())"


def _child_cpu():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _spawn(argv, env, cwd):
    """(wall, stdout, cpu, start) of one child process [s], started in the empty folder ``cwd``.

    Not in this process's folder: ``python -c`` puts its working directory first on sys.path, so
    a child started inside a checkout imports that checkout's crane_twin, not its PYTHONPATH's
    (the ``--base`` figure would be this tree's).
    """
    cpu0 = _child_cpu()
    start = time.time()
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, cwd=cwd)
    wall = time.time() - start
    if proc.returncode != 0:
        raise SystemExit(f"{argv} failed:\n{proc.stderr[-2000:]}")
    return wall, proc.stdout, _child_cpu() - cpu0, start


def _phases(env, cwd):
    wall, out, _, start = _spawn([sys.executable, "-c", CHILD], env, cwd)
    data = json.loads(out.strip().splitlines()[-1])
    row, last = {}, start
    for name, t, _ in data["marks"]:
        row[name] = t - last
        last = t
    row["before integrating"] = data["marks"][-1][1] - start
    row["cpu before integrating"] = data["marks"][-1][2]
    row["modules"] = data["modules"]
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--base", type=Path, default=None,
                        help="a checkout of an earlier commit: its whole simulate process is timed too")
    args = parser.parse_args()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    py = sys.executable
    baselines = {"python -c pass": [py, "-c", "pass"], "import numpy": [py, "-c", "import numpy"],
                 "import numpy, yaml": [py, "-c", "import numpy, yaml"]}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cwd = tmp / "cwd"
        cwd.mkdir()
        warm = dict(env, CRANE_TWIN_CACHE_DIR=str(tmp / "cache"))
        _phases(warm, cwd)  # fills the cache
        procs = {"this tree": (warm, ROOT)}
        if args.base is not None:
            base = dict(os.environ, PYTHONPATH=str(args.base.resolve()), CRANE_TWIN_CACHE_DIR=str(tmp / "base-cache"))
            procs["base " + str(args.base)] = (base, args.base)
        simulate = {name: [py, "-c", SIMULATE, "simulate", "D1-F2-d20-F", "--duration", "0.01", "--quiet"]
                    for name in procs}
        for name, (penv, _) in procs.items():
            _spawn(simulate[name] + ["--out", str(tmp / "warm-up")], penv, cwd)  # fills its caches (numba's too)
        base_rows = {name: [] for name in baselines}
        rows = {state: [] for state in STATES}
        whole = {name: [] for name in procs}
        for k in range(args.repeat):
            for name, argv in baselines.items():
                wall, _, cpu, _ = _spawn(argv, env, cwd)
                base_rows[name].append((wall, cpu))
            rows["no cache"].append(_phases(dict(env, CRANE_TWIN_CACHE_DIR="off"), cwd))
            rows["new user"].append(_phases(dict(env, CRANE_TWIN_CACHE_DIR=str(tmp / f"empty{k}")), cwd))
            rows["warm"].append(_phases(warm, cwd))
            for name, (penv, _) in procs.items():
                wall, _, cpu, _ = _spawn(simulate[name] + ["--out", str(tmp / f"sim{k}")], penv, cwd)
                whole[name].append((wall, cpu))
    med = statistics.median
    print(f"start-up of a fresh process, median of {args.repeat} [s] (wall includes this machine's load; "
          f"CPU = user + system of the process)")
    for name, values in base_rows.items():
        print(f"  baseline {name:24s} wall {med(w for w, _ in values):6.3f} (min {min(w for w, _ in values):.3f})  "
              f"CPU {med(c for _, c in values):6.3f}")
    modules = sorted({m for state in STATES for r in rows[state] for m in r["modules"]})
    print(f"  modules a run imported of scipy, scipy.signal, numba: {', '.join(modules) or 'none'}")
    keys = ["imports", "parameters", "simulator", "first block", "before integrating", "cpu before integrating"]
    print(f"  {'crane-twin simulate phase':26s}" + "".join(f" {state:>10s}" for state in STATES))
    for key in keys:
        print(f"  {key:26s}" + "".join(f" {med(r[key] for r in rows[state]):10.3f}" for state in STATES))
    ref_wall, ref_cpu = (med(v[i] for v in base_rows["import numpy, yaml"]) for i in (0, 1))
    for name, values in whole.items():
        wall, cpu = med(w for w, _ in values), med(c for _, c in values)
        print(f"  whole `crane-twin simulate D1-F2-d20-F --duration 0.01` ({name}, warm): wall {wall:.3f} "
              f"(min {min(w for w, _ in values):.3f}), CPU {cpu:.3f}; / `import numpy, yaml`: wall "
              f"{wall / ref_wall:.2f}x, CPU {cpu / ref_cpu:.2f}x")


if __name__ == "__main__":
    main()
