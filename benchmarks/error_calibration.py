"""Issue 12's calibration must-show: for fig2 and rio_negative_lag at tolerances 1e-3, 1e-4, 1e-5
(step-size control, the scenarios' own settings otherwise), the true largest error of plant.vx and
plant.phi1 against a fixed-step run at h = 5e-5 s, and the run's error_estimate: true <= 3 x the
estimate and the estimate <= 10 x true. Also printed: the 5e-5 reference's own error (its
difference to h = 1e-4), which on the RIO loop over 40 s is as large as the errors measured.

Run: .venv/bin/python benchmarks/error_calibration.py [--stop-fig2 S] [--stop-rio S]
     [--scenarios fig2,rio_negative_lag]
(the whole runs take ~15 min on a loaded 2-core machine; references are cached in build/benchmarks/)
"""

from __future__ import annotations

import argparse

from reference_runs import SIGNALS, fixed, reference_error, scenario, timed, true_errors

TOLERANCES = (1e-3, 1e-4, 1e-5)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--stop-fig2", type=float, default=10.0)
    parser.add_argument("--stop-rio", type=float, default=40.0)
    parser.add_argument("--scenarios", default="fig2,rio_negative_lag")
    args = parser.parse_args()
    print(f"{'scenario':<17} {'stop':>5} {'tol':>6} {'signal':<11} {'true':>10} {'estimate':>10} {'true/est':>8}"
          f" {'ok':>3} {'steps':>6} {'rejected':>8}")
    failures = 0
    stops = {"fig2": args.stop_fig2, "rio_negative_lag": args.stop_rio}
    for name in args.scenarios.split(","):
        stop = stops[name]
        reference = fixed(name, stop, 5e-5)
        for tolerance in TOLERANCES:
            result, _, _ = timed(scenario(name, stop, tolerance=tolerance))
            for signal, true in true_errors(result, reference).items():
                estimate = result.error_estimate[signal]
                ok = estimate / 10 <= true <= 3 * estimate
                failures += not ok
                print(f"{name:<17} {stop:>5g} {tolerance:>6.0e} {signal:<11} {true:>10.3e} {estimate:>10.3e} "
                      f"{true / estimate:>8.2f} {'yes' if ok else 'NO':>3} {result.steps['accepted']:>6} "
                      f"{result.steps['rejected']:>8}", flush=True)
        own = reference_error(name, stop)
        print("  reference h = 5e-5 s, its own error ~ |y(1e-4) - y(5e-5)|: "
              + ", ".join(f"{s} {own[s]:.3e}" for s in SIGNALS), flush=True)
    print(f"{failures} of {2 * len(TOLERANCES) * len(SIGNALS)} rows outside [true/3, 10 true]")


if __name__ == "__main__":
    main()
