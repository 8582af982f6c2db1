"""The study report of a comparison directory (`cvpst.compare`), from its saved files only.

`write_report(dir)` reads ``pairs/*/pair.json``, ``summary.json`` and ``timeseries.csv``
(through `cvpst.study_dir.results_table`) and ``steady_1to1.csv``, and writes
``comparison.csv``, ``report.md``, ``report.html`` (the same content, by markdown-it-py) and
``figures/``. Nothing is solved again; the thesis-style efficiency maps (`cvpst.plots`)
are model maps, not results, and are drawn only when missing unless asked.
"""
from __future__ import annotations

import html
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from cvpst.equal_performance import section_lines
from cvpst.study_dir import REFERENCE_LAYOUT, TIE_PERCENT, CompareError, results_table, study_info
from cvpst.study_io import safe_name
from cvpst.validation import steady_table
from models.layouts import LAYOUTS
from models.powertrain import LOSS_COMPONENTS
from ocp.files import atomic_folder

#: the readings of the thesis's verdict: model variant -> what it stands for
READINGS = {"fox2003": "the thesis's reading (fox2003: its idle-CVT loss, pump on the locking layouts only, "
                       "traction only)",
            "default": "the physical reading (default: physical idle loss, pump on every clamped CVT, overrun)"}
CVPST_LAYOUTS = ("cvpst", "modified_cvpst", "direct_drive_cvpst")
THESIS_MAPS = ("fox2003", "default")
MODE_LEVELS = {"neutral": 0, "drive": 1, "split": 1, "lock": 2}
#: what the report writes into the study directory (`write_report`: replaced whole, or kept)
REPORT_NAMES = ("comparison.csv", "comparison.parquet", "fleet.csv", "report.md", "report.html", "figures/")


def _title(layout: str) -> str:
    return LAYOUTS[layout].title if layout in LAYOUTS else layout


def _f(value, fmt=".2f", nan="-") -> str:
    try:
        if value is None or (isinstance(value, float) and math.isnan(value)) or pd.isna(value):
            return nan
    except (TypeError, ValueError):
        pass
    return format(value, fmt)


def _md_table(header: list[str], rows: list[list[str]], align: str | None = None) -> list[str]:
    align = align or "l" + "r" * (len(header) - 1)
    sep = ["---:" if a == "r" else "---" for a in align]
    return ["| " + " | ".join(header) + " |", "| " + " | ".join(sep) + " |"] + \
        ["| " + " | ".join(str(c).replace("|", "/") for c in r) + " |" for r in rows]


# --- figures -----------------------------------------------------------------------
def _figure(**kw):
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kw)


def _colours(layouts):
    palette = {"shaft_cvt": "tab:gray", "cvpst": "tab:blue", "modified_cvpst": "tab:orange",
               "direct_drive_cvpst": "tab:green"}
    return {lay: palette.get(lay, f"C{i + 4}") for i, lay in enumerate(layouts)}


def _fig_losses(ok: pd.DataFrame, model: str, path: Path) -> Path:
    cycles = list(dict.fromkeys(ok["cycle"]))
    comps = [c for c in LOSS_COMPONENTS if ok[f"loss_{c}_kJ"].abs().max() > 1e-6] or list(LOSS_COMPONENTS)
    ncol = min(3, len(cycles))
    nrow = math.ceil(len(cycles) / ncol)
    fig = _figure(figsize=(4.2 * ncol, 3.2 * nrow + 0.6))
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for ax, cycle in zip(axes, cycles):
        part = ok[ok["cycle"] == cycle]
        x = np.arange(len(part))
        bottom = np.zeros(len(part))
        for i, c in enumerate(comps):
            values = part[f"loss_{c}_kJ"].to_numpy(dtype=float)
            ax.bar(x, values, bottom=bottom, color=f"C{i}", label=c)
            bottom += values
        ax.set_xticks(x, [lay.replace("_cvpst", "").replace("_", " ") for lay in part["layout"]], fontsize=8)
        ax.set_title(cycle, fontsize=9)
        ax.set_ylabel("loss (kJ)")
        ax.grid(axis="y", alpha=0.3)
    for ax in axes[len(cycles):]:
        ax.axis("off")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(comps), 7), fontsize=8)
    fig.suptitle(f"Transmission and driveline losses over each cycle by component (model {model})", fontsize=10)
    fig.savefig(path, dpi=110)
    return path


def _grouped_bars(ax, frame: pd.DataFrame, column: str, layouts: list[str], colours: dict, scale=1.0, fmt=".2f"):
    cycles = list(dict.fromkeys(frame["cycle"]))
    width = 0.8 / max(len(layouts), 1)
    for j, lay in enumerate(layouts):
        values = [frame.loc[(frame["cycle"] == c) & (frame["layout"] == lay), column] for c in cycles]
        values = [float(v.iloc[0]) * scale if len(v) and pd.notna(v.iloc[0]) else np.nan for v in values]
        x = np.arange(len(cycles)) + (j - (len(layouts) - 1) / 2) * width
        ax.bar(x, values, width=width, color=colours[lay], label=_title(lay))
        for xi, v in zip(x, values):
            if np.isnan(v):
                ax.text(xi, 0, "n/a", rotation=90, ha="center", va="bottom", fontsize=6)
    ax.set_xticks(np.arange(len(cycles)), cycles, rotation=30, ha="right", fontsize=8)
    ax.grid(axis="y", alpha=0.3)


def _fig_fuel(table: pd.DataFrame, model: str, path: Path) -> Path:
    layouts = list(dict.fromkeys(table["layout"]))
    fig = _figure(figsize=(max(6.0, 1.1 * table["cycle"].nunique() + 3), 4.2))
    ax = fig.subplots()
    frame = table.assign(fuel=np.where(table["success"], table["fuel_L_per_100km"], np.nan))
    _grouped_bars(ax, frame, "fuel", layouts, _colours(layouts))
    ax.set_ylabel("fuel (L/100 km)")
    ax.legend(fontsize=8, ncols=2)
    ax.set_title(f"Minimum fuel per layout and cycle ({table['solver'].iloc[0]}, model {model}); "
                 f"n/a: pair failed", fontsize=10)
    fig.savefig(path, dpi=110)
    return path


def _fig_lock(table: pd.DataFrame, model: str, path: Path) -> Path | None:
    layouts = [lay for lay in dict.fromkeys(table["layout"]) if lay in LAYOUTS and LAYOUTS[lay].has_lock]
    if not layouts:
        return None
    frame = table[table["layout"].isin(layouts)]
    frame = frame.assign(first=np.where(frame["success"], frame["time_to_first_lock_s"], np.nan),
                         share=np.where(frame["success"], frame["lock_time_fraction"], np.nan))
    fig = _figure(figsize=(max(7.0, 1.1 * frame["cycle"].nunique() + 3), 6.0))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    colours = _colours(layouts)
    _grouped_bars(ax1, frame, "first", layouts, colours)
    _grouped_bars(ax2, frame, "share", layouts, colours, scale=100.0)
    ax1.set_ylabel("time to first lock (s)")
    ax2.set_ylabel("time in lock (% of cycle)")
    ax1.legend(fontsize=8)
    ax1.set_title(f"When and how much the planetary locks at 1:1 (model {model}); n/a: never locks or pair failed",
                  fontsize=10)
    fig.savefig(path, dpi=110)
    return path


def _fig_traces(out: Path, table: pd.DataFrame, cycle: str, model: str, path: Path) -> Path | None:
    part = table[(table["cycle"] == cycle) & table["success"]]
    if part.empty:
        return None
    colours = _colours(list(LAYOUTS) + list(part["layout"]))
    fig = _figure(figsize=(11.0, 9.0))
    ax_v, ax_r, ax_m, ax_e = fig.subplots(4, 1, sharex=True, height_ratios=[1.2, 2, 1, 2])
    for k, r in enumerate(part.itertuples()):
        ts = pd.read_csv(out / "pairs" / r.pair / "timeseries.csv",
                         usecols=["t_s", "v_kmh", "mode", "ratio", "engine_speed_rpm"])
        t = ts["t_s"].to_numpy()
        if k == 0:
            ax_v.plot(t, ts["v_kmh"], color="k", linewidth=0.8)
        c = colours[r.layout]
        ax_r.step(t, ts["ratio"], where="post", color=c, linewidth=0.8, label=_title(r.layout))
        level = ts["mode"].map(MODE_LEVELS).to_numpy(dtype=float) + (k - (len(part) - 1) / 2) * 0.08
        ax_m.step(t, level, where="post", color=c, linewidth=0.8)
        ax_e.plot(t, ts["engine_speed_rpm"], color=c, linewidth=0.6)
    ax_v.set_ylabel("speed (km/h)")
    ax_r.set_ylabel("overall ratio\n(input/output)")
    ax_r.legend(fontsize=8, ncols=4, loc="upper right")
    ax_m.set_yticks([0, 1, 2], ["neutral", "drive/split", "lock"], fontsize=8)
    ax_m.set_ylim(-0.5, 2.5)
    ax_e.set_ylabel("engine speed (rpm)")
    ax_e.set_xlabel("time (s)")
    ax_v.set_title(f"Optimal schedules on {cycle}, all layouts ({part['solver'].iloc[0]}, model {model}); "
                   f"ratio blank in neutral", fontsize=10)
    for ax in (ax_v, ax_r, ax_m, ax_e):
        ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    return path


def draw_thesis_maps(fig_dir: Path, when: str) -> list[Path]:
    """The thesis-style efficiency maps (`cvpst.plots.thesis_figures`) of `THESIS_MAPS` in
    ``fig_dir/maps``: drawn if ``when`` is "always", or "missing" and some are missing."""
    from cvpst.plots import thesis_figures

    if when not in ("missing", "always", "never"):
        raise CompareError(f"thesis_maps must be 'missing', 'always' or 'never', got {when!r}")
    maps = fig_dir / "maps"
    paths = []
    for model in THESIS_MAPS:
        have = sorted(maps.glob(f"fig5-*_{model}.png"))
        if when == "always" or (when == "missing" and len(have) < 4):
            have = thesis_figures(model, maps)
        paths += have
    return paths


# --- the numbers of the report ---------------------------------------------------------
def _difference_rows(ok: pd.DataFrame, cycle: str) -> list[dict]:
    """Each layout against the common CVPST on one cycle: fuel in % and g and as energy; the
    positive engine work; the losses while fuelled (engine power > 0) by component, which
    fuel pays for, and the rest of the positive work (inertia, braking, which intervals are
    fuelled); the whole-cycle losses (overrun included, where a loss displaces braking)."""
    part = ok[ok["cycle"] == cycle].set_index("layout")
    if REFERENCE_LAYOUT not in part.index:
        return []
    ref = part.loc[REFERENCE_LAYOUT]
    rows = []
    for lay, r in part.iterrows():
        if lay == REFERENCE_LAYOUT:
            continue
        d = {"layout": lay, "fuel_percent": 100.0 * (r["fuel_g"] / ref["fuel_g"] - 1.0),
             "fuel_g": r["fuel_g"] - ref["fuel_g"], "fuel_energy": r["fuel_energy_kJ"] - ref["fuel_energy_kJ"],
             "work_positive": r["engine_work_positive_kJ"] - ref["engine_work_positive_kJ"],
             "loss_total": r["loss_total_kJ"] - ref["loss_total_kJ"]}
        for c in LOSS_COMPONENTS:
            d[c] = r[f"fuelled_loss_{c}_kJ"] - ref[f"fuelled_loss_{c}_kJ"]
        d["fuelled_total"] = r["fuelled_loss_total_kJ"] - ref["fuelled_loss_total_kJ"]
        d["rest"] = d["work_positive"] - d["fuelled_total"]
        rows.append(d)
    return rows


def _explain(row: dict) -> str:
    comps = sorted(LOSS_COMPONENTS, key=lambda c: -abs(row[c]))[:3]
    parts = [f"{c} {row[c]:+.1f}" for c in comps if abs(row[c]) >= 0.05]
    text = ", ".join(parts) if parts else "none differs by more than 0.05"
    return (f"{_title(row['layout'])}: {row['fuel_percent']:+.2f} % fuel ({row['fuel_energy']:+.0f} kJ of fuel "
            f"energy) for {row['work_positive']:+.1f} kJ of positive engine work, of which fuelled losses "
            f"{row['fuelled_total']:+.1f} kJ (largest, kJ: {text}) and the rest {row['rest']:+.1f} kJ")


def _cmp(delta_percent: float) -> str:
    if abs(delta_percent) < TIE_PERCENT:
        return "tie"
    return "better" if delta_percent < 0 else "worse"


def _verdict_lines(ok: pd.DataFrame, failed: pd.DataFrame, model: str) -> list[str]:
    """The thesis's two claims checked cycle by cycle for one model variant."""
    lines = []
    cycles = list(dict.fromkeys(ok["cycle"]))
    best_dd, n_dd, mod_vs_cvpst, best_any = [], 0, [], []
    for cycle in cycles:
        part = ok[ok["cycle"] == cycle].set_index("layout")["fuel_g"]
        three = part.reindex(list(CVPST_LAYOUTS)).dropna()
        if len(three) == 3:
            n_dd += 1
            winner = three.idxmin()
            second = three.drop(winner).min()
            margin = 100.0 * (second / three.min() - 1.0)
            best_dd.append((cycle, winner, margin))
        if {"cvpst", "modified_cvpst"} <= set(part.index):
            mod_vs_cvpst.append((cycle, 100.0 * (part["modified_cvpst"] / part["cvpst"] - 1.0)))
        best_any.append((cycle, part.idxmin()))
    if n_dd:
        wins = [c for c, w, m in best_dd if w == "direct_drive_cvpst"]
        others = [f"{c}: {w} best by {m:.2f} %" for c, w, m in best_dd if w != "direct_drive_cvpst"]
        ties = [c for c, w, m in best_dd if w == "direct_drive_cvpst" and m < TIE_PERCENT]
        lines.append(f"- *Direct-drive best of the three CVPST layouts*: on {len(wins)} of {n_dd} cycles"
                     + (f" (by less than {TIE_PERCENT} % on {', '.join(ties)})" if ties else "")
                     + (f"; not on {'; '.join(others)}" if others else "") + ".")
    else:
        lines.append("- *Direct-drive best*: not testable with this model (the three CVPST layouts are not all "
                     "solved on any cycle).")
    if mod_vs_cvpst:
        verdicts = {k: [c for c, d in mod_vs_cvpst if _cmp(d) == k] for k in ("better", "tie", "worse")}
        detail = ", ".join(f"{c} {d:+.2f} %" for c, d in mod_vs_cvpst)
        holds = not verdicts["better"]
        lines.append(f"- *Modified no better than the common CVPST*: {'holds' if holds else 'does not hold'} on the "
                     f"cycles: the modified CVPST uses less fuel on {len(verdicts['better'])}, ties (within "
                     f"{TIE_PERCENT} %) on {len(verdicts['tie'])} and uses more on {len(verdicts['worse'])} of "
                     f"{len(mod_vs_cvpst)} cycles (fuel against the common CVPST: {detail}).")
    else:
        lines.append("- *Modified no better than the common CVPST*: not testable with this model (no cycle with "
                     "both solved).")
    overall = [f"{c}: {_title(w)}" for c, w in best_any]
    if overall:
        lines.append(f"- Best layout overall, the shaft CVT included: {'; '.join(overall)}.")
    mod = ok[ok["layout"] == "modified_cvpst"]
    if not mod.empty:
        lines.append("- The modified CVPST's lock: " + "; ".join(
            f"{r.cycle} {100 * r.lock_time_fraction:.0f} % of the time, idle-CVT loss {r.cvt_loss_in_lock_kJ:.1f} kJ"
            for r in mod.itertuples()) + ".")
    missed = ok[ok["trace_miss_count"].fillna(0) > 0]
    if not missed.empty:
        lines.append("- Included with a trace miss (the trace followed as closely as the model allows; shortfall "
                     "against the cycle's traction energy): " + "; ".join(
            f"{r.layout} on {r.cycle} {r.trace_miss_count} interval(s), {r.trace_miss_energy_kJ:.1f} kJ = "
            f"{100 * r.trace_miss_energy_kJ / r.wheel_traction_kJ:.2g} %" for r in missed.itertuples()) + ".")
    if not failed.empty:
        hint = (" Pairs refused for a trace miss join with `cvpst compare --allow-trace-miss` (the miss reported)."
                if (failed["error"].str.contains("cannot follow the trace")).any() else "")
        lines.append("- Failed with this model, so left out of the counts above: " + "; ".join(
            f"{r.layout} on {r.cycle} ({_short_error(r)})" for r in failed.itertuples()) + "." + hint)
    return lines


def _first_line(text: str, limit: int = 160) -> str:
    line = (str(text).strip().splitlines() or [""])[0]
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _short_error(r) -> str:
    """A failed pair's error without the 'layout on cycle: ' prefix, one line."""
    text = str(r.error)
    prefix = f"{r.layout} on {r.cycle}: "
    return _first_line(text[len(prefix):] if text.startswith(prefix) else text)


# --- report.md ---------------------------------------------------------------------
def _markdown(out: Path, study: dict, table: pd.DataFrame, steady: pd.DataFrame, figures: dict,
              trace_cycle: str) -> str:
    models = [m for m in dict.fromkeys(list(study.get("models", [])) + list(table["model"])) if
              m in set(table["model"])]
    s = study.get("settings", {})
    ok_all = table[table["success"]]
    lines = ["# Transmission layouts compared over drive cycles", "",
             f"Minimum-fuel ratio and clutch-mode schedules, solver `{study.get('solver')}`, vehicle "
             f"`{study.get('vehicle')}`, model variant(s) {', '.join(f'`{m}`' for m in models) or '-'}; "
             f"mode-switch cost {s.get('mode_switch_cost_g')} g, minimum dwell {s.get('min_dwell_s')} s, ratio rate "
             f"limit {s.get('ratio_rate_max_per_s') or 'of the pump model'}. {len(table)} pairs "
             f"({len(ok_all)} solved, {len(table) - len(ok_all)} failed); study last run {study.get('updated', '-')}.",
             "",
             "Every number below is read from the saved pairs (`pairs/*/summary.json`, `timeseries.csv`) and "
             "`steady_1to1.csv`; `comparison.csv` holds them at full precision; `cvpst report` rewrites this file "
             "from them without solving. Losses are those of the transmission and driveline (CVT, gears, planetary, "
             "bearings, pump, launch clutch, final drive); friction braking is not a loss here.", ""]
    versions = sorted({v for v in table["code_sha256"].fillna("") if v})
    if len(versions) > 1:
        lines += [f"**Caution:** the pairs were solved with {len(versions)} versions of the solving code "
                  "(`code_sha256` in comparison.csv: models/, ocp/, drive_cycles/); for one version, run the study "
                  "again into a fresh directory.", ""]
    for model in models:
        part = table[table["model"] == model]
        lines += [f"## Results, model `{model}`", ""]
        rows = []
        for r in part.itertuples():
            if r.success:
                rows.append([r.cycle, _title(r.layout), _f(r.fuel_L_per_100km, ".3f"), _f(r.co2_g_per_km, ".1f"),
                             _f(r.fuel_g, ".1f"), _f(r.loss_total_kJ, ".1f"), _f(100 * r.lock_time_fraction, ".0f"),
                             _f(r.time_to_first_lock_s, ".0f"), _f(r.mode_switches, "d"),
                             f"{r.trace_miss_count} ({r.trace_miss_energy_kJ:.1f} kJ)" if r.trace_miss_count else "0",
                             _f(r.solve_time_s, ".1f")])
            else:
                rows.append([r.cycle, _title(r.layout), "failed", "", "", "", "", "", "", "", ""])
        lines += _md_table(["cycle", "layout", "fuel L/100 km", "CO2 g/km", "fuel g", "losses kJ", "lock % of time",
                            "first lock s", "switches", "trace miss (short)", "solve s"], rows, "llrrrrrrrrr")
        lines.append("")
        failed = part[~part["success"]]
        if not failed.empty:
            lines += ["Failed pairs (details in `pairs/<pair>/pair.json` and `error.txt`):", ""]
            lines += [f"- {r.layout} on {r.cycle}: {_short_error(r)}" for r in failed.itertuples()]
            lines.append("")
        missed = part[part["success"] & (part["trace_miss_count"].fillna(0) > 0)]
        if not missed.empty:
            lines += ["Pairs with a trace miss deliver less than the trace asks (the shortfall above); their fuel is "
                      "for the trace as followed, comparable between layouts as far as the shortfalls agree.", ""]

        ok = part[part["success"]]
        lines += [f"### Ranking per cycle, model `{model}`", ""]
        rows = []
        for cycle in dict.fromkeys(ok["cycle"]):
            cyc = ok[ok["cycle"] == cycle].sort_values("fuel_g")
            best = cyc["fuel_g"].iloc[0]
            rows.append([cycle] + [f"{i + 1}. {_title(r.layout)} {r.fuel_L_per_100km:.3f}"
                                   + ("" if i == 0 else f" (+{100 * (r.fuel_g / best - 1):.2f} %)")
                                   for i, r in enumerate(cyc.itertuples())])
        width = max((len(r) for r in rows), default=1)
        rows = [r + [""] * (width - len(r)) for r in rows]
        lines += _md_table(["cycle"] + [f"#{i}" for i in range(1, width)], rows, "l" * width) + [""]

        lines += [f"### Against the common CVPST, model `{model}`", "",
                  "Fuel of each layout against the common CVPST on the same cycle (negative: less fuel):", ""]
        others = [lay for lay in dict.fromkeys(ok["layout"]) if lay != REFERENCE_LAYOUT]
        rows, detail = [], []
        for cycle in dict.fromkeys(ok["cycle"]):
            diffs = {d["layout"]: d for d in _difference_rows(ok, cycle)}
            if not diffs:
                continue
            rows.append([cycle] + [_f(diffs[lay]["fuel_percent"], "+.2f") + " %" if lay in diffs else "-"
                                   for lay in others])
            detail.append((cycle, diffs))
        if rows:
            lines += _md_table(["cycle"] + [_title(lay) for lay in others], rows) + [""]
            lines += ["What explains it, per cycle (differences against the common CVPST, kJ over the cycle): the "
                      "fuel energy; the positive engine work it buys; the transmission and driveline losses while "
                      "the engine is fuelled (engine power > 0), by component, which the fuel pays for, and the "
                      "rest of the positive work (engine inertia, friction braking, which intervals are fuelled); "
                      "last, all losses over the cycle (in overrun a loss only displaces friction braking). A fuel "
                      "difference out of proportion with the work difference means that the schedule moved the "
                      "engine's operating points (speed, idle time).", ""]
            header = (["layout", "fuel %", "fuel g", "fuel kJ", "positive work kJ"]
                      + [f"{c} kJ" for c in LOSS_COMPONENTS] + ["fuelled losses kJ", "rest kJ", "all losses kJ"])
            keys = ["fuel_energy", "work_positive", *LOSS_COMPONENTS, "fuelled_total", "rest", "loss_total"]
            for cycle, diffs in detail:
                lines += [f"**{cycle}**", ""]
                lines += _md_table(header, [[_title(d["layout"]), _f(d["fuel_percent"], "+.2f"), _f(d["fuel_g"], "+.1f")]
                                            + [_f(d[k], "+.1f") for k in keys] for d in diffs.values()])
                lines += [""] + [f"- {_explain(d)}." for d in diffs.values()] + [""]
        else:
            lines += ["(no cycle with the common CVPST and another layout solved)", ""]

    # --- the thesis's verdict ---
    lines += ["## The thesis's verdict against the cycles", "",
              "Fox (2003, Sec. 5.6 and Table 5-3) compares the three CVPST layouts at the 1:1 ratio only, by the "
              "average of steady-state efficiencies over 250-4000 rpm and 20-120 N m input: common CVPST 85.8 %, "
              "modified 83.6 %, direct-drive 96.7 %. Its conclusion: the direct-drive CVPST is the most efficient "
              "of the three, and the modified CVPST (lock at 1:1, the CVT idling) is no better than the common "
              "CVPST. In the thesis's model the modified layout's loss at 1:1 is the idling CVT's drag, an "
              "extrapolation of a loaded-belt fit to zero load (docs/thesis-departures.md #8).", "",
              "The same averages from this package's models (`steady_1to1.csv`; grid 250-4000 rpm by 250, "
              "20-120 N m by 20):", ""]
    rows = [[_title(r.layout), r.mode, _f(100 * r.thesis_table_5_3, ".1f") + " %",
             _f(100 * r.model_fox2003, ".1f") + " %", _f(100 * r.model_default, ".1f") + " %"]
            for r in steady.itertuples()]
    lines += _md_table(["layout", "mode at 1:1", "thesis Table 5-3", "model fox2003", "model default"], rows,
                       "llrrr") + [""]
    lines += ["A cycle tests more than the 1:1 point: the CVPSTs spend much of a cycle in split mode at other ratios, "
              "at part load, in overrun and at standstill, and lock only where the optimum chooses 1:1; the fuel "
              "counts each loss through the engine's efficiency at the operating point it causes. The two readings "
              "differ in the idle CVT (thesis: its loaded-belt fit extrapolated to zero load; default: a physical "
              "no-load drag at reduced clamping), the pump (thesis: on the locking layouts only; default: on every "
              "clamped CVT) and overrun; see docs/thesis-departures.md (#7-#9, #11).", ""]
    for model, reading in READINGS.items():
        part = table[table["model"] == model]
        lines += [f"### {reading[0].upper() + reading[1:]}", ""]
        if part.empty:
            lines += [f"Not run in this study. Add it with `cvpst compare --model {model} --out {out}` (the pairs "
                      f"join this study; cycles and layouts as wanted), then `cvpst report {out}`.", ""]
            continue
        lines += _verdict_lines(part[part["success"]], part[~part["success"]], model) + [""]

    lines += ["## Figures", ""]
    captions = {"fuel": "Fuel per layout and cycle", "losses": "Losses by component per layout and cycle",
                "lock": "Time to first lock and share of time in lock",
                "traces": f"Ratio, mode and engine speed of every layout on {trace_cycle}"}
    for model in models:
        for kind in ("fuel", "losses", "lock", "traces"):
            path = figures.get((kind, model))
            if path is not None:
                rel = path.relative_to(out).as_posix()
                lines += [f"![{captions[kind]}, model {model}]({rel})", "", f"*{captions[kind]}, model {model}.*", ""]
    maps = figures.get(("maps", None)) or []
    if maps:
        lines += ["Thesis-style efficiency maps at 1:1 of the three CVPST layouts (cf. Fox 2003, Figs. 5-5 to 5-20), "
                  "both model variants:", ""]
        lines += [f"- [{p.name}]({p.relative_to(out).as_posix()})" for p in maps] + [""]
    lines += ["## Method and caveats", "",
              f"- Each pair is one optimisation of `ocp.optimise` (solver `{study.get('solver')}`) over the whole "
              "cycle; the shaft CVT baseline is optimised in the same way (not a causal policy).",
              "- US06 exceeds the reference car: it is solved with the trace followed as closely as possible and the "
              "miss reported; every other cycle must be followed (a miss fails the pair).",
              "- Lock share: time in lock mode over the cycle's duration (`lock_distance_fraction` in comparison.csv: "
              "share of the distance); time to first lock: start of the first interval in lock.",
              f"- Fuel differences below {TIE_PERCENT} % are read as ties in the verdicts (a judgement: the DP's "
              "0.01 ratio grid and the fixed mode-switch cost move a cycle's fuel by some tenths of a percent).",
              "- Engine efficiency in comparison.csv: positive engine work over fuel energy (lower heating value).",
              ""]
    return "\n".join(lines)


#: the most trips the report lists one by one (a larger fleet: counted per folder)
LISTED_TRIPS = 60


def _fleet_lines(study: dict, fleet: pd.DataFrame, reference: str, figure, out: Path,
                 table: pd.DataFrame) -> list[str]:
    """The report's section "Fleet" (fleet.csv, per vehicle folder where grouped, the savings
    figure, the trips kept and the trips skipped with their reasons)."""
    skipped = study.get("skipped_cycles", [])
    grouped = "group" in fleet
    lines = ["## Over all cycles: the fleet", "",
             f"Per layout over every cycle (trip) it followed (fleet.csv; distance-weighted; savings per trip against "
             f"{reference}; trips with a trace miss counted apart)"
             + ("; per folder of trips (a vehicle), then the fleet (all)" if grouped else "") + ":", ""]
    lines += _md_table((["folder"] if grouped else []) + ["layout", "trips", "km", "L/100 km", "CO2 g/km",
                                                          "saving median %", "p10 %", "p90 %", "trips with a miss"],
                       [([r.group] if grouped else []) +
                        [r.layout, str(r.trips), _f(r.distance_km, ".1f"), _f(r.fuel_L_per_100km, ".3f"),
                         _f(r.co2_g_per_km, ".1f"), _f(r.saving_median_percent, ".1f"), _f(r.saving_p10_percent, ".1f"),
                         _f(r.saving_p90_percent, ".1f"), str(r.trips_with_miss)] for r in fleet.itertuples()])
    lines.append("")
    if figure is not None:
        lines += [f"![Savings over the fleet]({figure.relative_to(out).as_posix()})", ""]
    trips = table.drop_duplicates("cycle")
    folders = trips.get("cycle_folder", pd.Series("", index=trips.index)).fillna("").replace("", ".")
    if len(trips) <= LISTED_TRIPS:
        kept = [f"`{c}`" + (f" ({f})" if grouped else "") for c, f in zip(trips["cycle"], folders)]
        lines += [f"{len(trips)} trip(s) kept: " + ", ".join(kept) + ".", ""]
    else:
        counts = folders.value_counts().sort_index()
        lines += [f"{len(trips)} trips kept, per folder: " + ", ".join(f"{f} {n}" for f, n in counts.items())
                  + " (every trip in comparison.csv).", ""]
    if skipped:
        lines += [f"{len(skipped)} trip file(s) could not be read and were skipped:", ""]
        lines += [f"- `{p['file']}`: {_first_line(p['reason'], 300)}" for p in skipped] + [""]
    return lines


def markdown_to_html(text: str, title: str = "report") -> str:
    """The report's Markdown as a standalone HTML page (markdown-it-py, CommonMark with pipe
    tables; raw HTML in the text is escaped, not passed through)."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(text)
    style = ("body{font-family:sans-serif;max-width:80em;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:0.5em 0;font-size:0.9em}"
             "td,th{border:1px solid #ccc;padding:0.2em 0.5em}th{background:#eee}img{max-width:100%}")
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
            f"<style>{style}</style></head><body>\n" + body + "</body></html>\n")


# --- the entry point -----------------------------------------------------------------
def write_report(out_dir, trace_cycle: str | None = None, thesis_maps: str = "missing",
                 executor=None) -> list[Path]:
    """comparison.csv, report.md, report.html and figures/ of the study in ``out_dir``, from
    its saved files only; returns the paths written. ``trace_cycle``: the cycle of the
    trace figure (default: the study's, else its first cycle); ``thesis_maps``: draw the
    thesis-style maps if "missing" (default), "always" or "never". ``executor``: a
    `concurrent.futures` executor that draws the figures in parallel (else one by one)."""
    out = Path(out_dir)
    study = study_info(out)
    table = results_table(out)
    if table.empty:
        raise CompareError(f"{out}: no finished pair to report on yet")
    with atomic_folder(out, REPORT_NAMES, "report") as stage:  # the report is replaced whole, or kept
        paths = _write_report(out, stage.path, study, table, trace_cycle, thesis_maps, executor)
        return [stage.final(p) for p in paths]


def _write_report(out: Path, staged: Path, study: dict, table: pd.DataFrame, trace_cycle, thesis_maps,
                  executor) -> list[Path]:
    """The report of the study in ``out``, written into ``staged`` (the pairs read from ``out``)."""
    from cvpst.fleet import fleet_figure, fleet_table, reference_layout

    paths = [staged / "comparison.csv", staged / "fleet.csv", staged / "comparison.parquet"]
    table.to_csv(paths[0], index=False, float_format="%.17g")
    table.to_parquet(paths[2], index=False)
    reference = reference_layout(dict.fromkeys(table["layout"]), study.get("fleet_reference"))
    fleet = fleet_table(table, reference, study.get("group_by", "none"))
    fleet.to_csv(paths[1], index=False, float_format="%.17g")
    steady_path = out / "steady_1to1.csv"
    if not steady_path.exists():  # a model table, not a solve; saved so that the report reads it
        steady_path = staged / "steady_1to1.csv"
        steady_table().to_csv(steady_path, index=False, float_format="%.17g")
    steady = pd.read_csv(steady_path)

    from cvpst.study_dir import _canonical_cycle

    cycles = list(dict.fromkeys(table["cycle"]))
    wanted = _canonical_cycle(trace_cycle or study.get("trace_cycle") or "wltc_class3b")
    trace = wanted if wanted in cycles else cycles[0]
    fig_dir = staged / "figures"
    fig_dir.mkdir()
    if thesis_maps != "always" and (out / "figures" / "maps").is_dir():  # model maps: kept, not drawn again
        shutil.copytree(out / "figures" / "maps", fig_dir / "maps",
                        ignore=lambda folder, names: [n for n in names if n.startswith(".tmp-")])
    jobs = {}  # figure key -> (function, arguments)
    for model in dict.fromkeys(table["model"]):
        part = table[table["model"] == model]
        if not part["success"].any():  # every pair of the model failed: nothing to draw (the table says why)
            continue
        jobs[("losses", model)] = (_fig_losses, part[part["success"]], model, fig_dir / f"losses_{model}.png")
        jobs[("fuel", model)] = (_fig_fuel, part, model, fig_dir / f"fuel_{model}.png")
        jobs[("lock", model)] = (_fig_lock, part, model, fig_dir / f"lock_{model}.png")
        jobs[("traces", model)] = (_fig_traces, out, part, trace, model, fig_dir / f"traces_{safe_name(trace)}_{model}.png")
    jobs[("maps", None)] = (draw_thesis_maps, fig_dir, thesis_maps)
    jobs[("fleet", None)] = (fleet_figure, table, reference, fig_dir / "fleet_savings.png")
    if executor is None:
        figures = {key: f(*args) for key, (f, *args) in jobs.items()}
    else:
        futures = {key: executor.submit(f, *args) for key, (f, *args) in jobs.items()}
        figures = {key: future.result() for key, future in futures.items()}
    figures = {k: v for k, v in figures.items() if v}
    if not any(fig_dir.iterdir()):  # nothing drawn (no pair solved, no maps): no folder
        fig_dir.rmdir()
    # the report links the figures where they land: relative to the study directory
    linked = {k: ([out / p.relative_to(staged) for p in v] if isinstance(v, list) else out / v.relative_to(staged))
              for k, v in figures.items()}
    text = _markdown(out, study, table, steady, linked, trace)
    extra = section_lines(out, table)  # compare --final-drive equal:METRIC
    extra += _fleet_lines(study, fleet, reference, linked.get(("fleet", None)), out, table)
    if extra:
        text = text.replace("## Method and caveats", "\n".join(extra) + "\n## Method and caveats", 1)
    if trace != wanted:
        text = text.replace("## Figures\n", f"## Figures\n\n(The trace cycle {wanted} is not in this study; the "
                                            f"traces are of {trace}.)\n", 1)
    (staged / "report.md").write_text(text, encoding="utf-8")
    (staged / "report.html").write_text(markdown_to_html(text, "Layouts compared over drive cycles"), encoding="utf-8")
    paths += [staged / "report.md", staged / "report.html"]
    for key, value in figures.items():
        paths += value if isinstance(value, list) else [value]
    return paths
