// The step signals and running sums of the metrics (regen_mj/metrics.py, regen_mj/comfort.py's
// Wk weighting), step by step in C, so a run without a log needs no Python per step.

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "elemrd.h"

// Step n's metric signals (regen_mj/rollout.py _electrical without a log, and its DTL), into
// the S_STEP slots; the pending states (coil current, yield force, generator current) are set.
// `zr`: the road under the patch (read only with a road source and a body).
void step_signals(const Elemrd* e, mjtNum* s, double step, double x, double v, double force,
                         double zs, double zr, int elemrd, const AtX* g, double shape) {
  s[S_STEP_ACTIVE] = step >= e->metric_start;
  double dtl = 0.0;
  if (e->road_source && e->nbody) dtl = e->tire_stiffness * (zs - x - zr);
  s[S_STEP_DTL] = dtl;
  s[S_STEP_SWS] = x;
  s[S_STEP_PDIS] = force * v;  // the force MuJoCo applies (applied_force), as the numpy engine's F v
  double fa = 0.0, fe = 0.0, pload = 0.0, pcoil = 0.0;
  if (elemrd) {
    double y = s[S_PENDING + 2], i_coil = s[S_PENDING + 1], i_gen = s[S_PENDING + 3];
    fa = y * shape;
    if (e->inductive) {
      fe = g->emf * i_gen;
      pload = i_gen * i_gen * e->load_resistance;
    } else {
      fe = ((e->tabular ? e->inv_circuit : e->em_gain) * v) * g->ke2;
      pload = fe * v * e->load_share;
    }
    pcoil = i_coil * i_coil * e->coil_power_resistance;
  }
  s[S_STEP_PGEN] = fe * v;
  s[S_STEP_PLOAD] = pload;
  s[S_STEP_FA] = fa;
  s[S_STEP_FE] = fe;
  s[S_STEP_PCOIL] = pcoil;
}

// After step n's integration: its body acceleration `sma` through Wk (scipy.signal.sosfilt's
// direct form II transposed, operation for operation), and step n's signals into the sums if it
// counts (actuator `act` of the instance).
void sums_add(const Elemrd* e, mjtNum* s, const mjModel* m, const mjData* d, int act, double sma) {
  double aw = sma;
  mjtNum* z = s + S_WK;
  for (int i = 0; i < e->nwk; i++) {
    const double* c = e->wk + 6 * i;
    double out = c[0] * aw + z[2 * i];
    z[2 * i] = c[1] * aw - c[4] * out + z[2 * i + 1];
    z[2 * i + 1] = c[2] * aw - c[5] * out;
    aw = out;
  }
  if (s[S_STEP_ACTIVE] != 0) {
    double pgen = s[S_STEP_PGEN], pload = s[S_STEP_PLOAD], sws = s[S_STEP_SWS], dtl = s[S_STEP_DTL];
    s[S_SUM_N] += 1.0;
    s[S_SUM_SMA2] += sma * sma;
    s[S_SUM_DTL2] += dtl * dtl;
    s[S_SUM_SWS2] += sws * sws;
    s[S_SUM_PDIS] += s[S_STEP_PDIS];
    s[S_SUM_PGEN] += pgen;
    s[S_SUM_PGEN2] += pgen * pgen;
    s[S_SUM_PLOAD] += pload;
    s[S_SUM_PLOAD2] += pload * pload;
    s[S_SUM_FA2] += s[S_STEP_FA] * s[S_STEP_FA];
    s[S_SUM_FE2] += s[S_STEP_FE] * s[S_STEP_FE];
    s[S_SUM_PCOIL] += s[S_STEP_PCOIL];
    s[S_PEAK_SWS] = np_max(s[S_PEAK_SWS], fabs(sws));
    s[S_PEAK_PGEN] = np_max(s[S_PEAK_PGEN], pgen);
    s[S_PEAK_PLOAD] = np_max(s[S_PEAK_PLOAD], pload);
    if (e->nwk) {
      double square = aw * aw;
      s[S_WK_SUM2] += square;
      s[S_WK_SUM4] += square * square;
      s[S_WK_PEAK] = np_max(s[S_WK_PEAK], fabs(aw));
    }
    // the regime fractions' counts (metrics.py MetricAccumulator: |x| > limit, DTL >= static
    // load, |F| >= the clamp, on the force MuJoCo applied)
    s[S_COUNT_SWS] += fabs(sws) > e->stroke_limit;
    s[S_COUNT_LIFT] += dtl >= e->static_load;
    s[S_COUNT_SAT] += fabs(d->actuator_force[m->actuator_outadr[e->act[act]]]) >=
                      m->actuator_forcerange[2 * e->act[act] + 1];
  }
}
