"""Which rate the joint loads need: their variance above each candidate Nyquist frequency.

Integrates the cycle of each case at 10 kHz, keeps every step's joint
reactions (force magnitude |F| and bending moment |M_xy|, i.e. about the two
axes normal to the joint axis z, of the 7 crane joints), and prints per
candidate output rate (a divisor of 10 kHz)

- the largest share, over joints and the two signals, of the fluctuation's
  variance (mean removed) above that rate's Nyquist frequency, from the
  periodogram of the whole run: what the anti-alias filter must remove;
- the largest relative change of DEL_3 and DEL_5 when the signal is first
  decimated to that rate by the twin's own anti-alias filter
  (:class:`crane_twin.model.decimation.Decimator`), against the 10 kHz signal.

Run: .venv/bin/python benchmarks/loads_spectrum.py [--cases D1-F2-d20-F ...]
"""
import argparse
import time

import numpy as np

from crane_twin.cycle import RUN_DURATION_S
from crane_twin.fatigue.rainflow import count_cycles, damage_equivalent_range
from crane_twin.model import Simulator, load_parameters
from crane_twin.model.decimation import Decimator

RATES_HZ = (50, 100, 200, 250, 500, 1000)


def full_rate_loads(params, case, duration_s):
    """(n, 7) |F| [N] and (n, 7) bending |M_xy| [N·m] at every 0.1 ms step."""
    sim = Simulator(params, case)
    interp = sim.trajectory.interpolator()
    n_total, block = int(round(duration_s * 1e4)), 5000
    force, bending = [], []
    while sim.time_ns < n_total * sim.step_ns:
        n = min(block, n_total - sim.time_ns // sim.step_ns)
        t = sim.time_ns + (sim.step_ns // 2) * np.arange(2 * n + 1, dtype=np.int64)
        out = sim.advance(*interp.sample(t))
        force.append(np.linalg.norm(out.reaction_force, axis=2))
        bending.append(np.hypot(out.reaction_moment[:, :, 0], out.reaction_moment[:, :, 1]))
    return np.concatenate(force), np.concatenate(bending)


def share_above(signal, rate_hz, f_hz):
    """Share of the variance of ``signal`` (mean removed) at frequencies above ``f_hz``."""
    power = np.abs(np.fft.rfft(signal - signal.mean(), axis=0)) ** 2
    f = np.fft.rfftfreq(signal.shape[0], 1.0 / rate_hz)
    return power[f > f_hz].sum(axis=0) / power[1:].sum(axis=0)


def del_change(signal, factor):
    """Largest relative change of DEL_3 / DEL_5 over the columns when decimated by ``factor``."""
    low = Decimator(factor, signal.shape[1]).process(signal)
    worst = 0.0
    for j in range(signal.shape[1]):
        full, dec = count_cycles(signal[:, j]), count_cycles(low[:, j])
        for m in (3, 5):
            a, b = damage_equivalent_range(full, m), damage_equivalent_range(dec, m)
            worst = max(worst, abs(b / a - 1.0))
    return worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["D1-F2-d20-F", "D0-F1-d0-E"])
    parser.add_argument("--duration", type=float, default=RUN_DURATION_S)
    args = parser.parse_args()
    params = load_parameters()
    print(f"{'case':<13} {'rate Hz':>8} {'var>Nyq |F|':>12} {'var>Nyq |Mb|':>13} {'dDEL |F|':>9} {'dDEL |Mb|':>10}")
    for case in args.cases:
        cpu = time.process_time()
        force, bending = full_rate_loads(params, case, args.duration)
        for rate in RATES_HZ:
            sf = share_above(force, 1e4, rate / 2).max()
            sb = share_above(bending, 1e4, rate / 2).max()
            factor = 10_000 // rate
            print(f"{case:<13} {rate:>8} {100 * sf:>11.3g}% {100 * sb:>12.3g}% {100 * del_change(force, factor):>8.2g}% "
                  f"{100 * del_change(bending, factor):>9.2g}%")
        print(f"  ({time.process_time() - cpu:.1f} CPU s)")


if __name__ == "__main__":
    main()
