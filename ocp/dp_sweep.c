/* The forward sweep of the dynamic programme in ocp/dp.py (see `solve_dp` there).

   Compiled once by models.compiled.library (cc -O2, no fast-math, no FMA contraction:
   the arithmetic is done in the order written) together with the C code CasADi generates
   for models.constraints.engine_rule, which ocp/dp.py puts before this file with the
   positions of its inputs and outputs (RULE_<NAME>, RULE_OUT_<NAME>): the engine side of
   every move (inertia, pump, brake share, trace miss, torque window) is that function,
   not a copy of it. Called through ctypes, one chunk of intervals at a time.

   States s = 0..S-1 (all modes): mode_of[s], grid_of[s] (index 0..G-1 of its CVT state on
   the uniform grid; neutral's is the launch ratio, where the CVT is parked), drive_of[s] (1
   where the ratio rate drives the pump), neutral_of[s]; order[] the states sorted by grid
   index, those of grid index g at order[first[g] .. first[g + 1]). Per interval k of the chunk and state s ([K][S], C order):
   torque_base/zero/cap/floor, energy (J w^2/2), speed w, pump torque per W, torque limits, wheel
   power per N m, steady fuel and steady engine torque, ok (the candidate is admissible
   at all). Per interval: dt, braking, wheel demand, can_go_on[k][m] (mode m can serve the
   interval in full: its dwell may be cut short), band[k] (grid steps the state may move),
   pump_power[k][0..B] (extra pump power of a move of that many steps), held[k][d] (time a
   mode entered at k-1-d has been held at k).

   A move i -> j costs, lexicographically, first the energy short (integer mJ, so sums
   are exact and the order total), then fuel in g: the steady fuel of j plus the change
   the move's coupling makes, read from the bilinear fuel table (the table's error cancels
   at zero coupling), plus switch_g for a mode switch, allowed after the dwell time
   (`held` >= dwell_s, or the counter saturated) or where the held mode cannot go on.
   Ties go to the lowest state index. Values are [S][D] (D dwell counters: the intervals
   a mode has been held beyond its first, saturating); `back` (optional, [K][S][D])
   receives each reached cell's predecessor as the flat index s * D + d of the interval
   before.

   Returns -1, or the chunk's first interval with no reachable state, or -2 (out of memory). */
#include <math.h>
#include <stdlib.h>

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("O3") /* vectorised loops; still IEEE arithmetic in the order written */
#endif

#define SHORT_INF 0x3fffffffffffffffLL

/* The bilinear fuel table at speed w: the two rows and the weight between them. */
typedef struct {
  const double *lower, *upper;
  double weight;
} table_rows;

static inline table_rows rows_at(double w, double w0, double dw, long nw, long nt, const double *table) {
  table_rows r;
  double x = (w - w0) / dw;
  long i;
  if (x < 0.0) x = 0.0;
  if (x > nw - 1.000001) x = nw - 1.000001;
  i = (long)x;
  r.lower = table + i * nt;
  r.upper = table + (i + 1) * nt;
  r.weight = x - i;
  return r;
}

static inline double table_fuel(table_rows r, double t, double t0, double dtq, long nt) {
  double y = (t - t0) / dtq, b;
  long j;
  if (y < 0.0) y = 0.0;
  if (y > nt - 1.000001) y = nt - 1.000001;
  j = (long)y;
  b = y - j;
  return (1.0 - r.weight) * ((1.0 - b) * r.lower[j] + b * r.lower[j + 1])
         + r.weight * ((1.0 - b) * r.upper[j] + b * r.upper[j + 1]);
}

static inline int better(long long s1, double f1, long long s2, double f2) {
  return s1 < s2 || (s1 == s2 && f1 < f2);
}

long dp_sweep(long S, long K, long D, long M, const long *mode_of, const long *grid_of, const unsigned char *drive_of,
              const unsigned char *neutral_of, long G, const long *order, const long *first,
              const double *torque_base, const double *torque_zero, const double *torque_cap,
              const double *torque_floor, const double *energy,
              const double *w,
              const double *per_w, const double *t_max, const double *t_mot, const double *per_nm,
              const double *fuel_base, const double *torque_steady, const unsigned char *ok, const double *dt,
              const unsigned char *braking, const double *demand_W, const unsigned char *can_go_on, const long *band,
              const double *pump_power, long B, const double *held, double dwell_s, double switch_g, double w0,
              double dw, long nw, double t0, double dtq, long nt, const double *table, long long *short_v,
              double *fuel_v, double *energy_prev, int *back) {
  long size = S * D, k, i, j, d, a, p, L, g;
  long long *short_n = malloc(sizeof(long long) * size);
  double *fuel_n = malloc(sizeof(double) * size);
  /* the live sources of an interval, in the order of `order` (grid index, then state):
     state, grid index, engine energy before, its live cells (counter d, may it switch) */
  long *src = malloc(sizeof(long) * S), *src_grid = malloc(sizeof(long) * S), *src_mode = malloc(sizeof(long) * S);
  double *src_energy = malloc(sizeof(double) * S);
  long *nlive = malloc(sizeof(long) * S), *live = malloc(sizeof(long) * size);
  unsigned char *may_switch = malloc(size);
  long *at_grid = malloc(sizeof(long) * (G + 1)); /* the first live source of grid index >= g */
  long failed = -1;
  if (!short_n || !fuel_n || !src || !src_grid || !src_mode || !src_energy || !nlive || !live || !may_switch
      || !at_grid) {
    failed = -2;
    goto done;
  }
  for (k = 0; k < K; ++k) {
    const double step_dt = dt[k];
    const long row = k * S;
    const double *pump_k = pump_power + k * (B + 1);
    int reached = 0;
    for (a = 0; a < size; ++a) {
      short_n[a] = SHORT_INF;
      fuel_n[a] = INFINITY;
    }
    if (back)
      for (a = 0; a < size; ++a) back[k * size + a] = -1;
    /* the cells reached in the interval before, per source in grid order; whether each may
       switch mode (after the dwell time, saturated, or where its mode cannot go on) */
    L = 0;
    for (p = 0; p < S; ++p) {
      long n_i = 0;
      i = order[p];
      for (d = 0; d < D; ++d)
        if (short_v[i * D + d] != SHORT_INF) {
          live[L * D + n_i] = d;
          may_switch[L * D + n_i] = d == D - 1 || held[k * D + d] >= dwell_s - 1e-9 || !can_go_on[k * M + mode_of[i]];
          ++n_i;
        }
      if (!n_i) continue;
      nlive[L] = n_i;
      src[L] = i;
      src_grid[L] = grid_of[i];
      src_mode[L] = mode_of[i];
      src_energy[L] = energy_prev[i];
      ++L;
    }
    for (g = 0, p = 0; g <= G; ++g) {
      while (p < L && src_grid[p] < g) ++p;
      at_grid[g] = p;
    }
    for (j = 0; j < S; ++j) {
      long mj = mode_of[j], gj = grid_of[j], q, lo, hi, t;
      double f_steady, fuel_j, arg_v[RULE_N_IN], res_v[RULE_N_OUT];
      table_rows fuel_rows;
      const double *arg[RULE_N_IN];
      double *res[RULE_N_OUT];
      const int drive_j = drive_of[j];
      if (!ok[row + j]) continue;
      fuel_rows = rows_at(w[row + j], w0, dw, nw, nt, table);
      f_steady = table_fuel(fuel_rows, torque_steady[row + j], t0, dtq, nt);
      fuel_j = fuel_base[row + j];
      for (q = 0; q < RULE_N_IN; ++q) arg[q] = arg_v + q;
      for (q = 0; q < RULE_N_OUT; ++q) res[q] = res_v + q;
      arg_v[RULE_TORQUE_BASE_NM] = torque_base[row + j];
      arg_v[RULE_TORQUE_ZERO_NM] = torque_zero[row + j];
      arg_v[RULE_TORQUE_CAP_NM] = torque_cap[row + j];
      arg_v[RULE_TORQUE_FLOOR_NM] = torque_floor[row + j];
      arg_v[RULE_ENERGY_J] = energy[row + j];
      arg_v[RULE_ENGINE_SPEED_RAD_S] = w[row + j];
      arg_v[RULE_DT_S] = step_dt;
      arg_v[RULE_PUMP_TORQUE_PER_W] = per_w[row + j];
      arg_v[RULE_MAX_TORQUE_NM] = t_max[row + j];
      arg_v[RULE_MOTORING_TORQUE_NM] = t_mot[row + j];
      arg_v[RULE_BRAKING] = braking[k];
      arg_v[RULE_NEUTRAL] = neutral_of[j] ? 1.0 : 0.0;
      arg_v[RULE_WHEEL_POWER_PER_NM] = per_nm[row + j];
      arg_v[RULE_WHEEL_POWER_DEMAND_W] = demand_W[k];
      arg_v[RULE_TOLERANCE_NM] = 0.0; /* a solver choosing: no tolerance */
      arg_v[RULE_PUMP_POWER_W] = 0.0;
      /* every move into j from the live sources within the ratio-rate band (grid indices
         gj - band .. gj + band: a slice of the live sources), in their order; staying in
         the mode advances the dwell counter, a switch resets it */
      lo = gj - band[k] < 0 ? 0 : gj - band[k];
      hi = gj + band[k] > G - 1 ? G - 1 : gj + band[k];
      for (p = at_grid[lo]; p < at_grid[hi + 1]; ++p) {
        long long move_s;
        double move_f;
        const int same = src_mode[p] == mj;
        if (drive_j) {
          long steps = src_grid[p] > gj ? src_grid[p] - gj : gj - src_grid[p];
          arg_v[RULE_PUMP_POWER_W] = pump_k[steps < B ? steps : B];
        }
        arg_v[RULE_ENERGY_PREV_J] = src_energy[p];
        engine_rule(arg, res, 0, 0, 0);
        if (res_v[RULE_OUT_ADMISSIBLE] < 0.5) continue;
        /* mJ, rounded (short >= 0) */
        move_s = (long long)(res_v[RULE_OUT_POWER_SHORT_W] * step_dt * 1000.0 + 0.5);
        move_f = 1e3 * step_dt
                 * (fuel_j + (table_fuel(fuel_rows, res_v[RULE_OUT_ENGINE_TORQUE_NM], t0, dtq, nt) - f_steady));
        i = src[p];
        for (t = 0; t < nlive[p]; ++t) {
          long cell_from, cell_to;
          long long s_total;
          double f_total;
          d = live[p * D + t];
          cell_from = i * D + d;
          if (same) {
            cell_to = j * D + (d + 1 < D - 1 ? d + 1 : D - 1);
            f_total = fuel_v[cell_from] + move_f;
          } else {
            if (!may_switch[p * D + t]) continue;
            cell_to = j * D;
            f_total = fuel_v[cell_from] + move_f + switch_g;
          }
          s_total = short_v[cell_from] + move_s;
          if (better(s_total, f_total, short_n[cell_to], fuel_n[cell_to])) {
            short_n[cell_to] = s_total;
            fuel_n[cell_to] = f_total;
            if (back) back[k * size + cell_to] = (int)cell_from;
          }
        }
      }
    }
    for (a = 0; a < size && !reached; ++a) reached = short_n[a] != SHORT_INF;
    if (!reached) {
      failed = k;
      goto done;
    }
    /* a cell held longer has every move of one held shorter: where it is no worse, the
       shorter one is dominated and dropped (the optimum's value is unchanged) */
    for (j = 0; j < S; ++j) {
      long long s_best = SHORT_INF;
      double f_best = INFINITY;
      for (d = D - 1; d >= 0; --d) {
        a = j * D + d;
        if (short_n[a] == SHORT_INF) continue;
        if (!better(short_n[a], fuel_n[a], s_best, f_best)) {
          short_n[a] = SHORT_INF;
          fuel_n[a] = INFINITY;
        } else {
          s_best = short_n[a];
          f_best = fuel_n[a];
        }
      }
    }
    for (a = 0; a < size; ++a) {
      short_v[a] = short_n[a];
      fuel_v[a] = fuel_n[a];
    }
    for (j = 0; j < S; ++j) energy_prev[j] = energy[row + j];
  }
done:
  free(short_n);
  free(fuel_n);
  free(src);
  free(src_grid);
  free(src_mode);
  free(src_energy);
  free(nlive);
  free(live);
  free(may_switch);
  free(at_grid);
  return failed;
}
