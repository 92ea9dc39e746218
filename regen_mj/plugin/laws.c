// The control laws of controllers/*.py (skyhook family, LQR, PID) and the semi-active clipping
// layer of regen_mj/semiactive.py, operation for operation. A new native law is one case here plus
// one Python class naming it (regen_mj/plugin/laws.py).

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "elemrd.h"

const char* const kLawNames[] = {"current", "constant", "passive", "skyhook", "groundhook", "hybrid",
                                 "lqr", "pid"};

// The desired force [N] of law e->law from the body velocity bv, the strut's v and x, the body
// point zs and the road zr; the PID's leaky integral goes into the pending slot of s.
double law_desired(const Elemrd* e, mjtNum* s, double bv, double v, double x, double zs, double zr) {
  const mjtNum* p = s + S_PARAM;
  double desired, integral = s[S_INTEGRAL];
  switch (e->law) {
    case LAW_SKYHOOK: desired = p[0] * bv; break;
    case LAW_GROUNDHOOK: desired = -p[0] * (bv - v); break;
    case LAW_HYBRID: desired = p[0] * bv - p[1] * (bv - v); break;
    case LAW_LQR:
      desired = p[0] * bv + p[1] * (bv - v) + p[2] * x + p[3] * (zs - x - zr);
      break;
    case LAW_PID:
      integral *= p[3];
      integral += p[4] * bv;
      desired = p[0] * bv + p[1] * integral + p[2] * s[S_ACCEL];
      break;
    default: desired = 0.0;
  }
  s[S_PENDING + S_INTEGRAL - S_COMMAND] = integral;
  return desired;
}

// SemiActiveLayer.current: the coil current that realises `desired` [N] as far as it can.
// Fa_ideal = F - (F0 + Fe + Fc): semiactive.py takes the passive part from the law at y = 0
// (the steady force with y = 0: damping v + 0 tanh(v / v_eps) + Fc, `bingham` = tanh(v / v_eps)).
double layer_current(const Elemrd* e, double desired, double v, const AtX* g, double bingham) {
  double a = desired - (g->damping * v + 0.0 * bingham + g->cog);
  double t = tanh(v * e->inv_v_eps);
  double c1 = a * t;
  c1 = (c1 > 0.0) ? a / t : 0.0;
  if (e->saturate) c1 = np_min(c1, e->max_yield);
  else if (c1 > e->max_yield) c1 = 0.0;
  return interp(c1, &e->inverse);
}

