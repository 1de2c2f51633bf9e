"""The friction study's quick measure loop (docs/model.md, "Friction and the paper's findings").

Runs ``simulate`` for five cases and evaluates the comfort indices over
t <= 13 s (the paper's t): PV_RMS per location [m/s²], kurtosis and crest
factor of the rigid seat (seat_mount) and feet per axis, SV_RMS [m/s²], T15 [h].

    .venv/bin/python benchmarks/measure_friction.py [CONFIG|-] [CASE ...]
"""
import sys
import time

import numpy as np

from crane_twin.comfort import evaluate
from crane_twin.model import load_parameters, simulate

CASES = ["D1-F1-d0-F", "D1-F2-d0-F", "D1-F2-d20-F", "D0-F2-d20-F", "D1-F2-d0-E"]
LOCATIONS = ["seat_mount", "seat", "backrest", "feet"]


def main(argv):
    cfg = argv[0] if argv and argv[0] != "-" else None
    cases = argv[1:] or CASES
    params = load_parameters(cfg) if cfg else load_parameters()
    print("case          PV_RMS: rigid   seat   back   feet | K rigid x y z     | Cf rigid x y z  | K feet x y z"
          "      | SV_RMS  T15 [h]")
    for case in cases:
        t0 = time.process_time()
        r = simulate(params, case, duration_s=13.0)
        n = int(round(13.0 * 1000.0))
        rep = evaluate({loc: np.asarray(r.acceleration[loc])[:n] for loc in LOCATIONS}, 1000.0)
        L = rep["locations"]

        def row(loc, key, L=L):
            return " ".join(f"{L[loc][a][key]:5.1f}" for a in "xyz")

        print(f"{case:13s} " + " ".join(f"{L[loc]['pv_rms']:6.3f}" for loc in LOCATIONS)
              + f" | {row('seat_mount', 'kurtosis')} | {row('seat_mount', 'crest_factor')} | {row('feet', 'kurtosis')}"
              + f" | {rep['sv_rms']:6.3f} {rep['t15'] / 3600:8.0f}   ({time.process_time() - t0:.1f} s CPU)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
