"""Start-up of a fresh ``crane-twin simulate`` process: what it spends before it integrates.

Every figure is a fresh interpreter, timed from the parent's spawn
(``time.time()`` on both sides) and, inside the child, by phase:

- ``imports``: ``crane_twin.cli.simulate`` and the model (numpy, numba);
- ``parameters``: ``load_parameters()`` (YAML, validation);
- ``simulator``: ``Simulator(params, case)``: the first compiled kernel
  (numba's own first-use set-up plus the cached machine code), the static
  equilibrium (a Newton solve, or the per-user cache's entry);
- ``first block``: one 1 ms block through ``simulate``'s pieces (setpoint
  kernel, the RK4 kernel, the anti-alias designs and their kernel).

Each phase is measured twice in the same run: with the ahead-of-time
kernels (:mod:`crane_twin.model.kernels`, the default once the venv step
built them) and, as the baseline, with ``CRANE_TWIN_KERNELS=jit`` (numba
loading its on-disk cache, the product before them). Beside them, baselines
of the same kind: ``python -c pass``, ``import numpy``, ``import numba``, and
a process that loads one trivial cached ``@njit`` function (numba's floor),
plus the whole ``crane-twin simulate --duration 0.01`` process.

Four states of the start-up cache (:mod:`crane_twin.model.diskcache`):
"warm" finds everything (a rerun); "new params" finds the anti-alias designs
but not the equilibrium (the first process of a new parameter file or case:
every variant of a design study); "new user" has an empty per-user cache and
finds the designs beside the package (the venv step puts them there); "no
cache" runs with ``CRANE_TWIN_CACHE_DIR=off`` (the designs need
scipy.signal, ~0.8 s, and the equilibrium its Newton solve).

    python benchmarks/bench_startup.py [--repeat 5]
"""
import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, sys, time
t0, c0 = time.time(), time.process_time()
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
from crane_twin.model import kernels
print(json.dumps({"marks": marks, "scipy_signal": "scipy.signal" in sys.modules,
                  "scipy": "scipy" in sys.modules, "backend": kernels.backend(), "numba": "numba" in sys.modules}))
"""

STATES = ("no cache", "new user", "new params", "warm")
TRIVIAL = "from numba import njit\n@njit(cache=True)\ndef f(x):\n    return x + 1\n"


def _child_cpu():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _spawn(argv, env, cwd=None):
    """(start, end, stdout, cpu) of one child process [s]."""
    cpu0 = _child_cpu()
    start = time.time()
    proc = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True)
    end = time.time()
    if proc.returncode != 0:
        raise SystemExit(f"{argv} failed:\n{proc.stderr[-2000:]}")
    return start, end, proc.stdout, _child_cpu() - cpu0


def _phases(env):
    start, end, out, _ = _spawn([sys.executable, "-c", CHILD], env)
    data = json.loads(out.strip().splitlines()[-1])
    row, last = {}, start
    for name, t, _ in data["marks"]:
        row[name] = t - last
        last = t
    row["before integrating"] = data["marks"][-1][1] - start
    row["cpu before integrating"] = data["marks"][-1][2]
    row["process"] = end - start
    row["scipy.signal imported"] = data["scipy_signal"]
    row["backend"] = data["backend"]
    row["numba imported"] = data["numba"]
    return row


def _median(rows, key):
    return statistics.median(r[key] for r in rows)


def _seed_designs(src: Path, dst: Path):
    """A per-user cache holding only the anti-alias designs of ``src`` (not the equilibria)."""
    dst.mkdir()
    for f in src.glob("antialias-*.npy"):
        shutil.copy(f, dst / f.name)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "CRANE_TWIN_KERNELS"}
    backends = {"aot": env, "jit": dict(env, CRANE_TWIN_KERNELS="jit")}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "triv").mkdir()
        (tmp / "triv" / "trivial_njit.py").write_text(TRIVIAL)
        py = sys.executable
        baselines = {
            "python -c pass": [py, "-c", "pass"],
            "import numpy": [py, "-c", "import numpy"],
            "import numba": [py, "-c", "import numba"],
            "one cached @njit function": [py, "-c", "import trivial_njit; trivial_njit.f(1)"],
        }
        _spawn(baselines["one cached @njit function"], env, cwd=tmp / "triv")  # compile it into its cache
        cache = tmp / "cache"
        for name, benv in backends.items():
            _phases(dict(benv, CRANE_TWIN_CACHE_DIR=str(cache)))  # fills the cache (and any stale numba cache)
        results = {name: [] for name in baselines}
        cpus = {name: [] for name in baselines}
        rows = {(b, state): [] for b in backends for state in STATES}
        whole = {b: [] for b in backends}
        for k in range(args.repeat):
            for name, argv in baselines.items():
                s, e, _, cpu = _spawn(argv, env, cwd=tmp / "triv")
                results[name].append(e - s)
                cpus[name].append(cpu)
            for b, benv in backends.items():
                rows[b, "no cache"].append(_phases(dict(benv, CRANE_TWIN_CACHE_DIR="off")))
                rows[b, "new user"].append(_phases(dict(benv, CRANE_TWIN_CACHE_DIR=str(tmp / f"empty-{b}{k}"))))
                _seed_designs(cache, tmp / f"new-{b}{k}")
                rows[b, "new params"].append(_phases(dict(benv, CRANE_TWIN_CACHE_DIR=str(tmp / f"new-{b}{k}"))))
                warm_env = dict(benv, CRANE_TWIN_CACHE_DIR=str(cache))
                rows[b, "warm"].append(_phases(warm_env))
                s, e, _, cpu = _spawn([py, "-c", "import sys; from crane_twin.cli import main; sys.exit(main())",
                                       "simulate", "--duration", "0.01", "--quiet", "--out", str(tmp / "sim")],
                                      warm_env)
                whole[b].append((e - s, cpu))
    print(f"start-up of a fresh process, median of {args.repeat} [s] (wall includes this machine's load; "
          f"CPU = user + system of the process)")
    for name, values in results.items():
        print(f"  baseline {name:30s} wall {statistics.median(values):6.3f} (min {min(values):.3f})  "
              f"CPU {statistics.median(cpus[name]):6.3f}")
    for b in backends:
        used = {r["backend"] for state in STATES for r in rows[b, state]}
        numba = any(r["numba imported"] for state in STATES for r in rows[b, state])
        print(f"  kernels {b}: backend used {'/'.join(sorted(used))}, numba imported: {numba}")
    keys = ["imports", "parameters", "simulator", "first block", "before integrating", "cpu before integrating"]
    head = "".join(f" {b + ' ' + state:>15s}" for b in backends for state in STATES)
    print(f"  {'crane-twin simulate phase':26s}{head}")
    for key in keys:
        cells = "".join(f" {_median(rows[b, state], key):15.3f}" for b in backends
                        for state in STATES)
        print(f"  {key:26s}{cells}")
    for state in STATES:
        a, j = (_median(rows[b, state], "before integrating") for b in ("aot", "jit"))
        print(f"  before integrating, {state:10s}: aot {a:.3f} s, jit {j:.3f} s, ratio jit/aot {j / a:.2f}x")
    for b in backends:
        print(f"  whole `crane-twin simulate --duration 0.01` process ({b}, warm): wall "
              f"{statistics.median(w for w, _ in whole[b]):.3f} (min {min(w for w, _ in whole[b]):.3f})  "
              f"CPU {statistics.median(c for _, c in whole[b]):.3f}")


if __name__ == "__main__":
    main()
