//---------------------------------- the self-powered loop (regen_mj/energy.py) ---------------------
//
// EnergyChain, one strut, operation for operation (same operands, same order): the winding through
// the diode bridge solved exactly over the step (harvest), the converter's resistor emulation at Ra,
// the driver's coil current capped by what the store can give (supply), the store's compensated
// update, and the accounts (terms summed with Kahan's compensation in advance). docs/energy.md
// has the circuit; every number comes from the config (the vehicle file's [elemrd.energy]).

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "config.h"
#include "energy.h"
#include "layout.h"

// np.sign: -1, 0, 1 (NaN stays NaN)
static inline double np_sign(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : (x == 0 ? 0.0 : x)); }

// One required loop parameter in its range (lo < x, or lo <= x with closed; x <= hi); a warning
// naming the key and the range otherwise (energy.py's EnergyParams checks, for a config made by hand).
static int energy_number(const mjModel* m, int instance, const char* key, double lo, int closed, double hi,
                         int allow_inf, double* out) {
  if (read_number(m, instance, key, 0, 1, allow_inf, out)) return -1;
  if ((closed ? *out >= lo : *out > lo) && *out <= hi) return 0;
  mju_warning("regen_mj.elemrd: %s = %g: accepted range is %s%g to %g", key, *out, closed ? "" : "above ", lo, hi);
  return -1;
}

int energy_parse(const mjModel* m, int instance, Energy* c, double r0, double ra, double winding_l,
                        double coil_r, double coil_l, double dt) {
  double vd, c_store, leak, vmin, vmax, v0;
  if (energy_number(m, instance, "rectifier_forward_voltage", 0, 1, INFINITY, 0, &vd) ||
      energy_number(m, instance, "converter_efficiency", 0, 0, 1, 0, &c->eta_c) ||
      energy_number(m, instance, "driver_efficiency", 0, 0, 1, 0, &c->eta_d) ||
      energy_number(m, instance, "store_capacitance", 0, 0, INFINITY, 0, &c_store) ||
      energy_number(m, instance, "store_esr", 0, 1, INFINITY, 0, &c->esr) ||
      energy_number(m, instance, "store_leakage_resistance", 0, 0, INFINITY, 1, &leak) ||
      energy_number(m, instance, "store_voltage_min", 0, 0, INFINITY, 0, &vmin) ||
      energy_number(m, instance, "store_voltage_max", vmin, 0, INFINITY, 0, &vmax) ||
      energy_number(m, instance, "store_initial_voltage", 0, 0, vmax, 0, &v0)) {
    return -1;
  }
  if (!(coil_r > 0)) {  // the driver's draw I^2 R_c and its quadratic in I need a coil resistance
    mju_warning("regen_mj.elemrd: the self-powered loop (store_capacitance) needs coil_resistance > 0 [ohm]");
    return -1;
  }
  c->r0 = r0;
  c->ra = ra;
  c->open = isinf(ra);
  c->r = r0 + ra;
  c->inductance = winding_l;
  c->tau = c->open ? 0.0 : winding_l / c->r;
  c->drop = 2.0 * vd;  // two diodes conduct
  c->capacitance = c_store;
  c->floor = 0.5 * c_store * (vmin * vmin);
  c->ceiling = 0.5 * c_store * (vmax * vmax);
  c->initial = 0.5 * c_store * (v0 * v0);
  c->leak_factor = isinf(leak) ? 0.0 : 2.0 * dt / (c_store * leak);
  if (c->leak_factor >= 1.0) {
    mju_warning("regen_mj.elemrd: store_leakage_resistance = %g ohm: accepted range is above 2 dt / C = %g ohm",
                leak, 2.0 * dt / c_store);
    return -1;
  }
  c->coil_r = coil_r;
  c->half_l = 0.5 * coil_l;
  c->coil_quadratic = coil_r * dt + 0.5 * coil_l;
  return 0;
}

void energy_reset(const Energy* c, mjtNum* en) {
  memset(en, 0, NENERGY * sizeof(mjtNum));
  en[E_STORE] = en[E_PENDING + E_STORE] = c->initial;
  en[E_MET] = en[E_PENDING + E_MET] = 1.0;
}

// EnergyChain._segment: exponential from i_a toward target for time span (i_b, integral i, of i^2).
static void energy_segment(double tau, double i_a, double target, double span, double* i_b, double* q1,
                           double* q2) {
  double decay = exp(-span / tau);
  double a1 = -tau * expm1(-span / tau);
  double a2 = -0.5 * tau * expm1(-2.0 * span / tau);
  double d = i_a - target;
  *i_b = target + d * decay;
  *q1 = target * span + d * a1;
  *q2 = target * target * span + 2.0 * target * d * a1 + d * d * a2;
}

// EnergyChain.harvest: the winding through the bridge at EMF emf [V]; step n's winding current,
// terms 0-4 and signals into the pending slots of `en`; returns the step-mean current [A] (the
// force's) and the converter's delivery [J] in *delivered.
double energy_harvest(const Energy* c, mjtNum* en, double emf, double dt, double* delivered) {
  double i0 = en[E_WINDING], drop = c->drop;
  double q1, q2, rect, i1;
  if (c->open) {
    q1 = q2 = rect = i1 = 0.0;
  } else if (c->tau == 0.0) {
    double mag = np_max(fabs(emf) - drop, 0.0) / c->r;
    i1 = copysign(mag, emf);
    q1 = i1 * dt;
    q2 = i1 * i1 * dt;
    rect = drop * fabs(q1);
  } else {
    // conducting side at the step's start: the current's sign, or, from zero, the EMF's
    double free = np_sign(emf) * (fabs(emf) > drop);
    double s1 = np_sign(i0);
    if (s1 == 0) s1 = free;
    double target1 = (emf - drop * s1) / c->r;
    int crosses = s1 * target1 < 0;  // the target lies on the other side: reaches zero at t0
    double ratio = crosses ? fabs(i0) / fabs(target1) : INFINITY;
    double t0 = c->tau * log1p(ratio);
    crosses = crosses && t0 < dt;
    double span1 = crosses ? t0 : dt;
    if (s1 == 0) {
      span1 = 0.0;
      target1 = 0.0;
    }
    double i_mid, q1a, q2a;
    energy_segment(c->tau, i0, target1, span1, &i_mid, &q1a, &q2a);
    if (crosses) {  // exactly zero at the crossing, then the other side, or blocked
      i_mid = 0.0;
      double s2 = free;
      double span2 = s2 != 0 ? dt - span1 : 0.0;
      double target2 = s2 != 0 ? (emf - drop * s2) / c->r : 0.0;
      double q1b, q2b;
      energy_segment(c->tau, i_mid, target2, span2, &i1, &q1b, &q2b);
      if (s2 == 0) i1 = i_mid;
      q1 = q1a + q1b;
      q2 = q2a + q2b;
      rect = drop * (fabs(q1a) + fabs(q1b));
    } else {
      i1 = i_mid;
      q1 = q1a;
      q2 = q2a;
      rect = drop * fabs(q1a);
    }
  }
  mjtNum* t = en + E_TERM;
  mjtNum* g = en + E_SIGNAL;
  t[T_GENERATED] = emf * q1;
  t[T_COPPER] = c->r0 * q2;
  t[T_RECTIFIER] = rect;
  t[T_CONVERTER_INPUT] = c->open ? 0.0 : c->ra * q2;
  *delivered = t[T_CONVERTER_INPUT] * c->eta_c;
  t[T_CONVERTER_LOSS] = t[T_CONVERTER_INPUT] - *delivered;
  en[E_PENDING + E_WINDING] = i1;
  double mean = q1 / dt;
  g[G_RECTIFIED] = fabs(mean);
  g[G_LOAD] = t[T_CONVERTER_INPUT] / dt;
  g[G_COPPER] = t[T_COPPER] / dt;
  g[G_DELIVERED] = *delivered / dt;
  return mean;
}

// EnergyChain.supply_coil: the coil current [A] the store can carry, given the driver's `demand`
// and the coil current before the step `previous` [A]; the store's update into the pending slots.
double energy_supply(const Energy* c, mjtNum* en, double previous, double demand, double delivered,
                            double dt) {
  mjtNum* t = en + E_TERM;
  mjtNum* g = en + E_SIGNAL;
  double w = en[E_STORE];
  double leak = w * c->leak_factor;
  double eta_d = c->eta_d, half_l = c->half_l;
  double field_before = half_l * previous * previous;
  // the most the coil may draw: the store above its floor plus this step's delivery, less leakage
  double budget = np_max(w - leak - c->floor + delivered, 0.0);
  double cap = sqrt((budget * eta_d + field_before) / c->coil_quadratic);
  int met = demand <= cap;
  double current = met ? demand : cap;
  double coil_heat = c->coil_r * dt * current * current;
  double taken = coil_heat + (half_l * current * current - field_before);  // by the coil [J]
  double drawn = taken > 0 ? taken / eta_d : taken * eta_d;                // from the store [J]
  double net = delivered - drawn;
  // terminal current of the net power P at V: R_esr I^2 + V I = P (the root near P / V)
  double v = sqrt(2.0 * w / c->capacitance);
  double p = net / dt;
  double root = sqrt(np_max(v * v + 4.0 * c->esr * p, 0.0));
  double i_s = 2.0 * p / (v + root);
  double esr = c->esr * i_s * i_s * dt;
  // W += increment, compensated (Kahan); the shunt takes what exceeds C V_max^2 / 2
  double y = ((net - esr) - leak) - en[E_CARRY];
  double w_sum = w + y;
  double carry = (w_sum - w) - y;
  int full = (w_sum - carry) > c->ceiling;
  double stored = full ? c->ceiling : w_sum;
  en[E_PENDING + E_STORE] = stored;
  en[E_PENDING + E_CARRY] = full ? 0.0 : carry;
  en[E_PENDING + E_MET] = met;
  t[T_COIL] = coil_heat;
  t[T_DRIVER] = drawn - taken;
  t[T_ESR] = esr;
  t[T_LEAKAGE] = leak;
  t[T_DUMPED] = full ? (w_sum - c->ceiling) - carry : 0.0;
  t[T_MET] = met;
  t[T_SHORTFALL] = en[E_MET] != 0 && !met;
  g[G_VOLTAGE] = sqrt(2.0 * stored / c->capacitance);
  g[G_STORE_CURRENT] = i_s;
  g[G_DEMAND] = demand;
  g[G_MET] = met;
  return current;
}

// EnergyChain._count, then the commit: add step n's terms if it counts (the first counted step
// records the states before it and counts a window that opens short as one shortfall).
void energy_advance(mjtNum* en, int counted, double coil_before) {
  if (counted) {
    mjtNum* t = en + E_TERM;
    double voltage = en[E_SIGNAL + G_VOLTAGE];
    if (en[E_STARTED] == 0) {
      en[E_START + 0] = en[E_STORE];
      en[E_START + 1] = en[E_CARRY];
      en[E_START + 2] = en[E_WINDING];
      en[E_START + 3] = coil_before;
      en[E_STARTED] = 1.0;
      t[T_SHORTFALL] = t[T_MET] == 0;
      en[E_STORE_LOW] = voltage;
    } else {
      en[E_STORE_LOW] = np_min(en[E_STORE_LOW], voltage);
    }
    for (int k = 0; k < NTERM; k++) {
      double y = t[k] - en[E_SUM_CARRY + k];
      double total = en[E_SUM + k] + y;
      en[E_SUM_CARRY + k] = (total - en[E_SUM + k]) - y;
      en[E_SUM + k] = total;
    }
  }
  for (int i = 0; i < 4; i++) en[i] = en[E_PENDING + i];
}

