"""The NLP part by part (issue #29 D; run by hand, figures in bench/README.md).

    PYTHONPATH=. .venv/bin/python bench/bench_nlp_speed.py [--cycle wltc3b] [--layout shaft_cvt]
        [--integer dp,sur] [--repeat 3] [--timing]

`ocp.api.optimise(cycle, layout, "nlp")` in a warm process (one run first to build and
compile), each part timed where `optimise` calls it: the DP and its exact evaluation, the
NLP's start, the build, IPOPT (its function evaluations apart), the exact evaluation of the
optimum; with ``integer="sur"`` also the causal start, the relaxed solve, the rounding, the
DP over the rounded modes and the re-solve. The minimum over ``--repeat`` runs per part.
``--timing``: IPOPT's own timing statistics of one more run (factorisation apart).
"""
import argparse
import functools
import time
from collections import defaultdict

import sys

import ocp.api
import ocp.optimise  # noqa: F401  (the module; `ocp.optimise` is the function)
from ocp import OCPSettings, optimise

NLP = sys.modules["ocp.optimise"]

PARTS = defaultdict(float)


def timed(module, name, label):
    inner = getattr(module, name)

    @functools.wraps(inner)
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            PARTS[label] += time.perf_counter() - t0

    setattr(module, name, wrapper)


timed(ocp.api, "solve_dp", "DP")
timed(ocp.api, "evaluate_dp", "DP's exact evaluation")
timed(ocp.api, "dp_start", "start (from the DP)")
timed(ocp.api, "causal_start", "start (causal baseline)")
timed(NLP, "sum_up_rounding", "rounding")
timed(NLP, "_rounded_start", "re-solve start (DP over the rounded modes)")
timed(NLP, "_trajectory_of", "exact evaluation of the optimum")


def run(cycle, layout, settings):
    PARTS.clear()
    t0 = time.perf_counter()
    solution = optimise(cycle, layout, "nlp", settings=settings)
    total = time.perf_counter() - t0
    meta = dict(solution.meta, fuel_g=solution.summary["fuel_g"])
    parts = dict(PARTS)
    parts["build"] = meta["build_time_s"]
    if settings.integer == "sur":
        parts["relaxed solve"] = meta["relaxed_time_s"]
        parts["re-solve"] = meta["fixed_time_s"]
    else:
        parts["NLP solve"] = meta["ipopt_time_s"]
    parts["  of which function evaluations"] = meta["function_evaluation_time_s"]
    parts["total"] = total
    return parts, meta


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycle", default="wltc3b")
    ap.add_argument("--layout", default="shaft_cvt")
    ap.add_argument("--integer", default="dp,sur")
    ap.add_argument("--solver", default=None, help="OCPSettings.nlp_solver (default: the settings' default)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--timing", action="store_true", help="IPOPT's own timing statistics of one more run")
    args = ap.parse_args()
    for integer in args.integer.split(","):
        extra = {} if args.solver is None else {"nlp_solver": args.solver}
        settings = OCPSettings(integer=integer, **extra)
        run(args.cycle, args.layout, settings)  # build, compile, caches
        runs = [run(args.cycle, args.layout, settings) for _ in range(args.repeat)]
        meta = runs[-1][1]
        iters = (f"{meta['relaxed_iterations']} + {meta['fixed_iterations']}" if integer == "sur"
                 else f"{meta['iterations']}")
        print(f"{args.layout} on {args.cycle}, integer={integer}: fuel {meta['fuel_g']:.4f} g, objective "
              f"{meta['objective_g']:.6f} g, iterations {iters}")
        others = min(r[0]["total"] - sum(v for k, v in r[0].items() if k != "total" and not k.startswith(" "))
                     for r in runs)
        for key in runs[0][0]:
            values = [r[0].get(key, 0.0) for r in runs]
            print(f"  {key:34s} min {min(values):7.3f} s   median {sorted(values)[len(values) // 2]:7.3f} s")
        print(f"  {'the rest':34s} min {others:7.3f} s")
        if args.timing:
            timing = OCPSettings(integer=integer, print_level=5,
                                 ipopt_options=(("ipopt.print_timing_statistics", "yes"),), **extra)
            optimise(args.cycle, args.layout, "nlp", settings=timing)


if __name__ == "__main__":
    main()
