"""Benchmark: the DP near its limit (issue #29 C; run by hand; bench/README.md "The DP near
its limit (issue #29 C)").

    .venv/bin/python bench/bench_dp_speed.py [--runs 7]               # where the time goes
    .venv/bin/python bench/bench_dp_speed.py --against REF_CHECKOUT [--keep ref.json]  # the same optima?

Timing: `ocp.dp.solve_dp` on WLTC class 3b at 1 s, shaft_cvt, default settings, in a warm
process (compiled libraries cached): minimum and median of ``--runs`` runs of the whole DP,
of its stage data (`ocp.candidates.stage_data` and the band table) and of the rest (the C
sweep, the trace back).

``--against``: every layout on several cycles solved by the code of another checkout (a
subprocess with that checkout first on the path, e.g. ``git archive BASE | tar -x -C
/tmp/ref``) and by this one; the DP's optima (cost, energy short, state, mode, ratio and
engine speed per interval), the stage data (a hash of every flag and of every number of the
states admissible at all) and the states the causal controllers choose on two cycles must
be equal to the bit. ``--epa-list FILE --epa-cars N``: also the first N cars of the US EPA's
test car list as their record describes them (`models.vehicle_file.epa.spec_from_record`),
each on the shaft CVT: the DP's optimum and stage data on the HWFET, and every column of the
two certification runs' exact frames (`cvpst.certification`: FTP-75 from 25 degC, HWFET warm).
"""

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CYCLES = ("wltc3b", "us06", "udds", "nedc", "hwfet")
RESULT_KEYS = ("state", "modes", "ratio", "engine_speed_rad_s")
#: the cycles also driven by the causal controllers (their states compared)
CONTROLLED = ("wltc3b", "us06")
POLICIES = ("min_engine_speed", "best_efficiency", "receding_horizon")


def _timing(runs: int) -> None:
    import drive_cycles
    from models.powertrain import powertrain
    from models.vehicle import wheel_demand
    from ocp import dp

    pt = powertrain("shaft_cvt")
    demand = wheel_demand(drive_cycles.get("wltc3b"), pt.vehicle)
    dp.solve_dp(pt, demand)  # warm: compiled libraries loaded, fuel table cached
    total, cand = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        r = dp.solve_dp(pt, demand)
        total.append(time.perf_counter() - t0)
        cand.append(r["candidates_time_s"])
    rest = [a - b for a, b in zip(total, cand)]
    print(f"shaft_cvt on wltc3b at 1 s: {r['states']} states, {len(demand.dt_s)} intervals, cost {r['cost_g']!r} g")
    print("| part | min s | median s |")
    print("|---|---:|---:|")
    for name, values in (("solve_dp", total), ("stage data", cand), ("sweep and trace back", rest)):
        print(f"| {name} | {min(values):.3f} | {statistics.median(values):.3f} |")


def _digest(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    return hashlib.sha256(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes()).hexdigest()[:16]


def _save(path: str, layouts, cycles) -> None:
    """The optima and stage-data digests of the code on the path, as JSON."""
    import drive_cycles
    from models.powertrain import powertrain
    from models.vehicle import wheel_demand
    from ocp import candidates, dp
    from ocp.control import baseline, receding

    out = {}
    for layout in layouts:
        pt = powertrain(layout)
        for cycle in cycles:
            demand = wheel_demand(drive_cycles.get(cycle), pt.vehicle)
            r = dp.solve_dp(pt, demand)
            data = candidates.stage_data(pt, candidates.states(pt), demand)
            ok = data["ok"]
            out[f"{layout}/{cycle}"] = {
                "cost_g": r["cost_g"].hex(),
                "short_J": float(r["short_J"]).hex(),
                **{k: np.asarray(r[k]).tolist() for k in ("state", "modes")},
                **{k: [float(x).hex() for x in r[k]] for k in ("ratio", "engine_speed_rad_s")},
                # the numbers of the states admissible at all (`ok`), and every flag
                "stage_data": {
                    k: _digest(np.where(ok, v, 0) if v.shape == ok.shape and v.dtype != bool else v)
                    for k, v in sorted(data.items())
                },
            }
            if cycle in CONTROLLED:  # the causal controllers read the stage data too
                for name in POLICIES:
                    run = baseline.run_causal(
                        pt,
                        demand,
                        baseline.policy(name),
                        floors=name != receding.NAME,
                        at_limit=None if name == receding.NAME else receding.at_limit(baseline.ControllerSettings()),
                    )
                    out[f"{layout}/{cycle}"][f"policy {name}"] = _digest(run["state"])
            print(f"{layout}/{cycle}: cost {r['cost_g']!r} g, short {r['short_J']!r} J", file=sys.stderr, flush=True)
    Path(path).write_text(json.dumps(out))


def _frame_digests(frame) -> dict:
    from pandas.api.types import is_numeric_dtype

    return {c: _digest(frame[c].to_numpy(dtype=float if is_numeric_dtype(frame[c]) else str)) for c in frame.columns}


def _save_cars(path: str, epa_list: str, n_cars: int) -> None:
    """The real cars' optima, stage data and certification frames (digests), as JSON."""
    from cvpst.certification import _described, _runs, configurations
    from models.powertrain import as_powertrain
    from models.vehicle import wheel_demand
    import drive_cycles
    from ocp import candidates, dp

    out = {}
    for item in configurations(epa_list)[:n_cars]:
        _, spec = _described(item, Path(epa_list).name)
        if spec is None:
            continue
        pt = as_powertrain("shaft_cvt", "default", spec)
        demand = wheel_demand(drive_cycles.get("hwfet"), pt.vehicle)
        r = dp.solve_dp(pt, demand)
        data = candidates.stage_data(pt, candidates.states(pt), demand)
        ok = data["ok"]
        case = {
            "cost_g": r["cost_g"].hex(),
            "short_J": float(r["short_J"]).hex(),
            **{k: np.asarray(r[k]).tolist() for k in ("state", "modes")},
            **{k: [float(x).hex() for x in r[k]] for k in ("ratio", "engine_speed_rad_s")},
            "stage_data": {
                k: _digest(np.where(ok, v, 0) if v.shape == ok.shape and v.dtype != bool else v)
                for k, v in sorted(data.items())
            },
        }
        for run in _runs(spec):
            case[f"policy {run.cycle} frame"] = _frame_digests(run.simulate().frame)
        out[f"{item.vehicle_id}/{item.config}"] = case
        print(f"{item.vehicle_id}/{item.config}: HWFET DP cost {r['cost_g']!r} g", file=sys.stderr, flush=True)
    Path(path).write_text(json.dumps(out))


def _against(reference: str, layouts, cycles, kept: str | None, epa_list=None, n_cars=0) -> int:
    here = str(Path(__file__).resolve().parents[1])
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, root in (("reference", reference), ("this", here)):
            path = kept if (name == "reference" and kept) else os.path.join(tmp, f"{name}.json")
            if not (name == "reference" and kept and Path(kept).exists()):
                env = dict(os.environ, PYTHONPATH=root)
                subprocess.run(
                    [
                        sys.executable,
                        __file__,
                        "--save",
                        path,
                        "--layouts",
                        ",".join(layouts),
                        "--cycles",
                        ",".join(cycles),
                        *(["--epa-list", epa_list, "--epa-cars", str(n_cars)] if epa_list else []),
                    ],
                    env=env,
                    check=True,
                    cwd=root,
                )
            results[name] = json.loads(Path(path).read_text())
            if epa_list:
                results[name].update(json.loads(Path(path + ".cars.json").read_text()))
    bad = 0
    print("| case | cost g | DP optimum | stage data | controllers' states |")
    print("|---|---:|---|---|---|")
    for case, ref in results["reference"].items():
        new = results["this"][case]
        same = [k for k in ("cost_g", "short_J", *RESULT_KEYS) if ref[k] == new[k]]
        optimum = (
            "equal"
            if len(same) == 2 + len(RESULT_KEYS)
            else "DIFFER: " + ", ".join(k for k in ("cost_g", "short_J", *RESULT_KEYS) if k not in same)
        )
        differ = [k for k in ref["stage_data"] if ref["stage_data"][k] != new["stage_data"].get(k)]
        stage = "equal" if not differ else "DIFFER: " + ", ".join(differ)
        runs = [k for k in ref if k.startswith("policy ")]
        control = (
            (
                "equal"
                if all(ref[k] == new.get(k) for k in runs)
                else "DIFFER: " + ", ".join(k for k in runs if ref[k] != new.get(k))
            )
            if runs
            else "-"
        )
        bad += optimum != "equal" or stage != "equal" or control not in ("equal", "-")
        print(f"| {case} | {float.fromhex(ref['cost_g']):.6f} | {optimum} | {stage} | {control} |")
    print("all equal" if not bad else f"{bad} cases differ")
    return 1 if bad else 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--against", help="a checkout of the code to compare with (its root folder)")
    ap.add_argument("--keep", help="the reference's results: read from this JSON file if it exists, else written")
    ap.add_argument("--save", help=argparse.SUPPRESS)
    ap.add_argument("--layouts", default="all")
    ap.add_argument("--cycles", default=",".join(CYCLES))
    ap.add_argument("--epa-list", help="the US EPA's test car list (CSV): also compare its first --epa-cars cars")
    ap.add_argument("--epa-cars", type=int, default=6)
    args = ap.parse_args()
    from models.layouts import LAYOUTS

    layouts = list(LAYOUTS) if args.layouts == "all" else args.layouts.split(",")
    cycles = args.cycles.split(",")
    if args.save:
        _save(args.save, layouts, cycles)
        if args.epa_list:
            _save_cars(args.save + ".cars.json", args.epa_list, args.epa_cars)
    elif args.against:
        epa_list = os.path.abspath(args.epa_list) if args.epa_list else None
        sys.exit(_against(args.against, layouts, cycles, args.keep, epa_list, args.epa_cars))
    else:
        _timing(args.runs)


if __name__ == "__main__":
    main()
