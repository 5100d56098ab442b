"""Do the calibration's 95 % intervals hold the truth, and does it report drift only where
the truth moved?

Traces made by sim_core itself with known truth (``tests/sim_core/_calibration_cases.py``:
the GEISS X axis with friction and motor inertia off the preset; quantised scale, noisy
current and speed; each seed its own noise and its own 0 ... 1 mm shift of the moves, i.e.
its own quantisation pattern). Per seed, as the backend does it: a reference calibration
of a healthy trace from the preset, then a calibration of a worn trace (Coulomb, Stribeck
and viscous friction +30 %, everything else unchanged) started from the reference, both
selecting their parameters themselves. Then:

* coverage: the fraction of fitted values (both calibrations; ``J_total`` when the inertia
  pair was fitted as one) whose 95 % interval holds the truth;
* drift: every value both calibrations report (and ``J_total``) is judged with
  :func:`sim_core.calibration.significant_change` (``|delta| > 1.96 sqrt(u1^2 + u2^2)``);
  ``spurious_drift`` counts those reported drifted whose truth did not change,
  ``missed_drift`` those whose truth changed but were not reported.

Prints one line per seed and ``RESULT coverage_95=<fraction> spurious_drift=<count>
missed_drift=<count> n_values=<count> z_rms=<rms of (fitted - truth) / stderr, 1 when the
standard errors are exact, below 1 when they are conservative> converged=<fraction>
s_per_calibration=<s>``.

Run: ``.venv/bin/python benchmarks/calibration_coverage.py [--seeds N] [--duration S]
[--trace moves|gentle]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import sim_core  # noqa: E402
from sim_core._calibration_params import TOTAL, total_inertia  # noqa: E402
from sim_core.calibration import (  # noqa: E402
    CalibrationResult,
    calibrate,
    estimates,
    significant_change,
)
from tests.sim_core._calibration_cases import (  # noqa: E402
    X,
    gentle_trace,
    healthy,
    trace,
    truth,
    worn,
)


def truth_of(fit: CalibrationResult, machine_truth: dict[str, float]) -> dict[str, float]:
    """The true value of every name ``fit`` reports (``J_total`` from the machine's)."""
    out = dict(machine_truth)
    out[TOTAL] = total_inertia(fit.axis.kind, machine_truth)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=0.0, help="trace length, s (0: 2.7 s)")
    ap.add_argument(
        "--trace",
        choices=("moves", "gentle"),
        default="moves",
        help="moves: four brisk moves, speed and current recorded; gentle: the backend's demo "
        "trace (one slow move out and back, noisy scale, current only; 8 s)",
    )
    args = ap.parse_args()
    sim_core.warm_up()
    h, w = healthy(), worn()
    th, tw = truth(h), truth(w)
    covered = total = spurious = missed = converged = n_fits = 0
    zs: list[float] = []
    t_cal = 0.0
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        t0 = time.perf_counter()
        if args.trace == "gentle":
            ref = calibrate(X, *gentle_trace(h, seed, args.duration or 8.0))
            later = calibrate(ref.axis, *gentle_trace(w, seed + 1000, args.duration or 8.0))
        else:
            ref = calibrate(X, *trace(h, seed, args.duration))
            later = calibrate(ref.axis, *trace(w, seed + 1000, args.duration))
        t_cal += time.perf_counter() - t0
        n_fits += 2
        misses = []
        for fit, tv in ((ref, truth_of(ref, th)), (later, truth_of(later, tw))):
            converged += int(fit.converged)
            for p, (lo, hi) in fit.ci95.items():
                total += 1
                ok = lo <= tv[p] <= hi
                covered += int(ok)
                z = (fit.values[p] - tv[p]) / fit.stderr[p]
                zs.append(z)
                if not ok:
                    misses.append(f"{'ref' if fit is ref else 'worn'}:{p}({z:+.1f} sd)")
        e_ref, e_later = estimates(ref), estimates(later)
        drifted, flags = [], []
        for p in sorted(set(e_ref) & set(e_later)):
            (a, ua), (b, ub) = e_ref[p], e_later[p]
            sig = significant_change(a, ua, b, ub)
            t_ref, t_worn = truth_of(ref, th)[p], truth_of(later, tw)[p]
            changed = abs(t_worn / t_ref - 1.0) > 1e-9
            if sig:
                drifted.append(p)
            if sig and not changed:
                spurious += 1
                flags.append(f"spurious {p}")
            if changed and not sig:
                missed += 1
                flags.append(f"missed {p}")
        print(
            f"seed {seed}: ref {','.join(ref.params)} | worn {','.join(later.params)} | "
            f"drifted {','.join(drifted)} | misses {' '.join(misses) or '-'} | "
            f"{' '.join(flags) or 'ok'} | converged {int(ref.converged)}{int(later.converged)}",
            flush=True,
        )
    print(
        f"RESULT coverage_95={covered / total:.3f} spurious_drift={spurious} "
        f"missed_drift={missed} n_values={total} z_rms={np.sqrt(np.mean(np.square(zs))):.2f} "
        f"converged={converged / n_fits:.2f} "
        f"s_per_calibration={t_cal / n_fits:.2f}"
    )


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
