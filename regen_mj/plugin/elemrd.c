// The ELEMRD (energy-regenerative MR damper) and the road-following tire as MuJoCo engine plugins.
//
// Two actuator plugins (docs/native.md has the formulas, the config keys and the state layout):
//
//   regen_mj.elemrd  the ELEMRD force law of regen_mj/elemrd.py (Bingham MR damper, generator back
//                    EMF, cogging) with the coil/MR/winding dynamics, the semi-active clipping layer
//                    of regen_mj/semiactive.py and the standard laws of controllers/*.py;
//   regen_mj.tire    the tire spring Kt (zr - z_patch), pushing only, with zr read from the road
//                    profile stored in the model (a numeric field) at x = u t.
//
// As in MuJoCo's own mujoco.pid: the config is parsed and validated once in init (a bad config
// fails there, with a warning naming the key), the C object holds only that parsed config, and
// every state lives in mjData.plugin_state, so Batch, rollout and mj_copyData carry it (no copy
// callback: mj_copyData keeps the destination's own plugin_data, made by init from the same model).
//
// The operations mirror the numpy reference one for one (same operands, same order, np.interp's
// rules), so the plugin and the numpy law agree to rounding; the compiler must not contract
// a*b+c into fma (the build passes -ffp-contract=off).
//
// This file: the ELEMRD plugin's config (elemrd_create), its damper law with the coil, MR and
// winding dynamics (elemrd_compute) and the commit of its states (elemrd_advance). The other parts:
// laws.c (control laws, clipping layer), sums.c (metrics), energy.c (self-powered loop), road.c and
// tire.c (the road and the tire plugin), config.c (config keys and their bounds), layout.h (the
// state layout), register.c (registration and the exported layout table).

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "elemrd.h"

static void elemrd_free(Elemrd* e) {
  if (!e) return;
  free(e->c1.x); free(e->c1.y); free(e->inverse.x); free(e->inverse.y);
  free(e->ke.x); free(e->ke.y); free(e->fc.y);
  free(e->act); free(e->qadr); free(e->dadr);
  free(e);
}

static int count_actuators(const mjModel* m, int instance) {
  int n = 0;
  for (int i = 0; i < m->nu; i++) if (m->actuator_plugin[i] == instance) n++;
  return n;
}

// The self-powered loop runs where the config names a store (energy.py: ElemrdParams.energy set).
static int has_energy(const mjModel* m, int instance) { return config(m, instance, "store_capacitance") != NULL; }

int elemrd_nstate(const mjModel* m, int instance) {
  return (NSTATE + (has_energy(m, instance) ? NENERGY : 0)) * count_actuators(m, instance);
}

// The Bouc-Wen state after a displacement `stroke` [m], exactly (n = 1): elemrd.py bouc_wen_step,
// operation for operation (loading exponential, unloading until w = 0, then loading from 0).
static double bouc_wen_step(double w, double stroke, double yield_displacement, double a) {
  double d = stroke / yield_displacement;
  double sign = copysign(1.0, d);
  double xi = fabs(d);
  double u0 = sign * w;
  double start = np_max(u0, 0.0);
  double un = np_min(u0, 0.0);
  double rest, unload;
  if (a == 0.0) {
    rest = un + xi;
    unload = rest;
  } else {
    rest = xi - -log1p(a * un) / a;
    unload = un * exp(a * xi) + expm1(a * xi) / a;
  }
  double u = rest < 0.0 ? unload : start - (1.0 - start) * expm1(-rest);
  return sign * u;
}

static Elemrd* elemrd_create(const mjModel* m, int instance) {
  Elemrd* e = (Elemrd*)calloc(1, sizeof(Elemrd));
  double ra, r0;
  int n;
#define FAIL do { elemrd_free(e); return NULL; } while (0)
  if (read_number(m, instance, "c0", 0, 1, 0, &e->c0) || e->c0 < 0) {
    mju_warning("regen_mj.elemrd: c0 must be a number >= 0 [N s/m]");
    FAIL;
  }
  if (read_number(m, instance, "v_eps", 0, 1, 0, &e->v_eps) || !(e->v_eps > 0)) {
    mju_warning("regen_mj.elemrd: v_eps must be a number > 0 [m/s]");
    FAIL;
  }
  if (read_number(m, instance, "ra", 0, 1, 1, &ra) || !(ra > 0) ||
      read_number(m, instance, "r0", 0, 1, 0, &r0) || !(r0 > 0)) {
    mju_warning("regen_mj.elemrd: ra (> 0, inf = open circuit) and r0 (> 0) [ohm] are required");
    FAIL;
  }
  e->inv_v_eps = 1.0 / e->v_eps;
  e->load_resistance = ra;
  e->timestep = m->opt.timestep;
  if (read_number(m, instance, "metric_start_step", 0, 0, 0, &e->metric_start)) FAIL;
  if (read_number(m, instance, "stroke_limit", INFINITY, 0, 1, &e->stroke_limit) ||
      read_number(m, instance, "static_load", INFINITY, 0, 1, &e->static_load)) FAIL;
  {
    double* sos = NULL;
    int nsos = read_list(m, instance, "wk_sos", &sos);
    if (nsos < 0 || nsos % 6 || nsos > 6 * MAXWK) {
      mju_warning("regen_mj.elemrd: wk_sos: 6 numbers a section (b0 b1 b2 1 a1 a2), at most %d sections", MAXWK);
      free(sos);
      FAIL;
    }
    for (int i = 0; i < nsos; i++) e->wk[i] = sos[i];
    for (int i = 0; i < nsos / 6; i++) {
      if (e->wk[6 * i + 3] != 1.0) {
        mju_warning("regen_mj.elemrd: wk_sos: section %d: a0 must be 1", i);
        free(sos);
        FAIL;
      }
    }
    e->nwk = nsos / 6;
    free(sos);
  }
  e->circuit = ra + r0;
  e->inv_circuit = isinf(e->circuit) ? 0.0 : 1.0 / e->circuit;
  e->load_share = isinf(e->circuit) ? 0.0 : ra / e->circuit;
  // C1(I)
  int nc = read_list(m, instance, "yield_current", &e->c1.x);
  int nf = read_list(m, instance, "yield_force", &e->c1.y);
  if (nc < 2 || nf != nc || !strictly_increasing(e->c1.x, nc)) {
    mju_warning("regen_mj.elemrd: yield_current and yield_force: need equal lengths >= 2, currents "
                "strictly increasing");
    FAIL;
  }
  e->c1.n = nc;
  for (int i = 0; i < nc; i++) {
    if (e->c1.y[i] < 0 || (i && e->c1.y[i] < e->c1.y[i - 1])) {
      mju_warning("regen_mj.elemrd: yield_force must be >= 0 and non-decreasing");
      FAIL;
    }
  }
  if (read_number(m, instance, "max_current", 0, 1, 0, &e->max_current) || !(e->max_current > 0) ||
      e->max_current > e->c1.x[nc - 1]) {
    mju_warning("regen_mj.elemrd: max_current must lie in (0, last yield_current]");
    FAIL;
  }
  e->max_yield = interp(np_min(np_max(e->max_current, 0.0), e->max_current), &e->c1);
  // inverse table: keep the first of repeated forces (semiactive.py: np.diff(forces) > 0)
  e->inverse.x = (double*)malloc(nc * sizeof(double));
  e->inverse.y = (double*)malloc(nc * sizeof(double));
  n = 0;
  for (int i = 0; i < nc; i++) {
    if (i == 0 || e->c1.y[i] - e->c1.y[i - 1] > 0) {
      e->inverse.x[n] = e->c1.y[i];
      e->inverse.y[n] = e->c1.x[i];
      n++;
    }
  }
  e->inverse.n = n;
  if (n < 2) {
    mju_warning("regen_mj.elemrd: yield_force must rise somewhere (C1 is not invertible)");
    FAIL;
  }
  // generator: tables or analytic
  int nx = read_list(m, instance, "table_x", &e->ke.x);
  if (nx < 0) FAIL;
  if (nx) {
    int nk = read_list(m, instance, "table_ke", &e->ke.y);
    int nfc = read_list(m, instance, "table_fc", &e->fc.y);
    if (nx < 2 || nk != nx || nfc != nx || !strictly_increasing(e->ke.x, nx)) {
      mju_warning("regen_mj.elemrd: table_x, table_ke, table_fc: need equal lengths >= 2, x strictly "
                  "increasing");
      FAIL;
    }
    e->tabular = 1;
    e->ke.n = e->fc.n = nx;
    e->fc.x = e->ke.x;
  } else {
    double half_period, slot_pitch;
    if (read_number(m, instance, "ke_peak", 0, 1, 0, &e->ke_peak) ||
        read_number(m, instance, "ke_half_period", 0, 1, 0, &half_period) || !(half_period > 0) ||
        read_number(m, instance, "cogging_peak", 0, 1, 0, &e->cog_peak) || e->cog_peak < 0 ||
        read_number(m, instance, "slot_pitch", 0, 1, 0, &slot_pitch) || !(slot_pitch > 0)) {
      mju_warning("regen_mj.elemrd: the analytic generator needs ke_peak, ke_half_period > 0, "
                  "cogging_peak >= 0 and slot_pitch > 0 (or table_x, table_ke, table_fc)");
      FAIL;
    }
    e->ke_wavenumber = M_PI / half_period;
    e->ke_wavenumber2 = 2.0 * M_PI / half_period;
    e->cog_wavenumber = 2.0 * M_PI / slot_pitch;
    e->em_gain = isinf(e->circuit) ? 0.0 : e->ke_peak * e->ke_peak / e->circuit;
    e->em_gain_half = 0.5 * e->em_gain;
    e->damping_mean = e->c0 + 0.5 * e->em_gain;
  }
  // dynamics (elemrd.py ElemrdDynamics.__init__)
  double dt = m->opt.timestep;
  double tau_drv, coil_l, coil_r, supply, tau_mr, lg;
  if (read_number(m, instance, "tau_drv", 0, 0, 0, &tau_drv) || tau_drv < 0 ||
      read_number(m, instance, "coil_inductance", 0, 0, 0, &coil_l) || coil_l < 0 ||
      read_number(m, instance, "coil_resistance", 0, 0, 0, &coil_r) || coil_r < 0 ||
      read_number(m, instance, "supply_voltage", INFINITY, 0, 1, &supply) || !(supply > 0) ||
      read_number(m, instance, "tau_mr", 0, 0, 0, &tau_mr) || tau_mr < 0 ||
      read_number(m, instance, "winding_inductance", 0, 0, 0, &lg) || lg < 0) {
    mju_warning("regen_mj.elemrd: tau_drv, tau_mr [s], coil_inductance, winding_inductance [H], "
                "coil_resistance [ohm] must be >= 0 and supply_voltage > 0 [V] (inf: no limit)");
    FAIL;
  }
  e->a_drv = step_factor(dt, tau_drv);
  if (coil_l > 0) {
    if (!(coil_r > 0)) {
      mju_warning("regen_mj.elemrd: coil_inductance > 0 needs coil_resistance > 0 [ohm]");
      FAIL;
    }
    e->coil_mode = 2;
    e->b_c = -expm1(-dt * coil_r / coil_l);
    e->coil_ceiling = supply / coil_r;
  } else {
    e->coil_mode = tau_drv > 0 ? 1 : 0;
  }
  e->coil_power_resistance = coil_r;
  e->mr_lag = tau_mr > 0;
  e->a_mr = step_factor(dt, tau_mr);
  e->inductive = lg > 0 && isfinite(e->circuit);
  if (e->inductive) e->a_g = -expm1(-dt * e->circuit / lg);
  if (has_energy(m, instance)) {  // the self-powered loop: its bridge sets the generator current
    if (energy_parse(m, instance, &e->en, r0, ra, lg, coil_r, coil_l, dt)) FAIL;
    e->energy = 1;
    e->inductive = 1;
  }
  // MR law (elemrd.py Elemrd: "bingham" or "bouc-wen"; the yield_force table comes scaled)
  const char* mr_model = config(m, instance, "mr_model");
  if (mr_model && !strcmp(mr_model, "bouc-wen")) {
    double beta_ratio;
    if (read_number(m, instance, "bw_yield_displacement", 0, 1, 0, &e->bw_yield_displacement) ||
        !(e->bw_yield_displacement > 0) ||
        read_number(m, instance, "bw_beta_ratio", 0, 1, 0, &beta_ratio) || !(beta_ratio >= 0 && beta_ratio < 1)) {
      mju_warning("regen_mj.elemrd: mr_model bouc-wen needs bw_yield_displacement > 0 [m] and "
                  "0 <= bw_beta_ratio < 1");
      FAIL;
    }
    e->hysteretic = 1;
    e->bw_a = 2.0 * beta_ratio - 1.0;
  } else if (mr_model && strcmp(mr_model, "bingham")) {
    mju_warning("regen_mj.elemrd: mr_model = '%s': accepted are bingham, bouc-wen", mr_model);
    FAIL;
  }
  // law
  // mj_getPluginConfig gives "" for an absent key: law = "" cannot be told from no law (ctrl).
  const char* law = config(m, instance, "law");
  e->law = LAW_CTRL;
  if (law) {
    int found = 0;
    for (int i = 0; i < NLAW; i++) if (!strcmp(law, kLawNames[i])) { e->law = (Law)i; found = 1; }
    if (!found) {
      mju_warning("regen_mj.elemrd: law = '%s': accepted are current, constant, passive, skyhook, "
                  "groundhook, hybrid, lqr, pid", law);
      FAIL;
    }
  }
  double sat;
  if (read_number(m, instance, "saturate", 1, 0, 0, &sat) || (sat != 0 && sat != 1)) {
    mju_warning("regen_mj.elemrd: saturate must be 0 or 1");
    FAIL;
  }
  e->saturate = (int)sat;
  double* p = NULL;
  n = read_list(m, instance, "params", &p);
  if (n < 0 || n > NPARAM) {
    mju_warning("regen_mj.elemrd: params: at most %d numbers", NPARAM);
    free(p);
    FAIL;
  }
  for (int i = 0; i < n; i++) e->params[i] = p[i];
  free(p);
  e->nbody = 0;
  const char* body = config(m, instance, "body_joint");
  if (body) {
    char names[256];
    if (strlen(body) >= sizeof(names)) { mju_warning("regen_mj.elemrd: body_joint is too long"); FAIL; }
    strcpy(names, body);
    for (char* name = strtok(names, " \t,"); name; name = strtok(NULL, " \t,")) {
      int j = mj_name2id(m, mjOBJ_JOINT, name);
      if (j < 0) { mju_warning("regen_mj.elemrd: body_joint: '%s' is no joint", name); FAIL; }
      if (e->nbody == MAXBODY) { mju_warning("regen_mj.elemrd: body_joint: at most %d joints", MAXBODY); FAIL; }
      e->body_qpos[e->nbody] = m->jnt_qposadr[j];
      e->body_dof[e->nbody] = m->jnt_dofadr[j];
      e->nbody++;
    }
    double* w = NULL;
    int nw = read_list(m, instance, "body_weight", &w);
    if (nw < 0 || (nw && (nw != e->nbody || w[0] != 1))) {
      mju_warning("regen_mj.elemrd: body_weight: one weight per body_joint, the first 1");
      free(w);
      FAIL;
    }
    for (int i = 0; i < e->nbody; i++) e->body_weight[i] = nw ? w[i] : 1.0;
    free(w);
    if (!nw && e->nbody > 1) { mju_warning("regen_mj.elemrd: several body_joint need body_weight"); FAIL; }
  }
  if (e->law > LAW_PASSIVE && !e->nbody) {
    mju_warning("regen_mj.elemrd: law '%s' observes the body: config body_joint is required", kLawNames[e->law]);
    FAIL;
  }
  const char* tire = config(m, instance, "tire");
  if (tire) {
    int a = mj_name2id(m, mjOBJ_ACTUATOR, tire);
    if (a < 0) { mju_warning("regen_mj.elemrd: tire = '%s': no actuator of that name", tire); FAIL; }
    int ti = m->actuator_plugin[a];
    if (ti >= 0) {
      if (road_parse(m, ti, &e->road) || read_number(m, ti, "stiffness", 0, 1, 0, &e->tire_stiffness)) FAIL;
      e->road_source = 2;
      e->road_state = m->plugin_stateadr[ti];
    } else {
      e->road_source = 1;
      e->road_ctrl = a;
      e->tire_stiffness = m->actuator_gainprm[a * mjNGAIN];
    }
  }
  if (e->law == LAW_LQR && !e->road_source) {
    mju_warning("regen_mj.elemrd: law 'lqr' observes the tire deflection: config tire is required");
    FAIL;
  }
  // actuators: joint transmission with gear -1 (F > 0 pushes body down, wheel up: the paper's sign)
  e->nact = count_actuators(m, instance);
  if (!e->nact) { mju_warning("regen_mj.elemrd: no actuator uses instance %d", instance); FAIL; }
  e->act = (int*)malloc(e->nact * sizeof(int));
  e->qadr = (int*)malloc(e->nact * sizeof(int));
  e->dadr = (int*)malloc(e->nact * sizeof(int));
  n = 0;
  for (int i = 0; i < m->nu; i++) {
    if (m->actuator_plugin[i] != instance) continue;
    int jnt = m->actuator_trnid[2 * i];
    int type = m->actuator_trntype[i];
    int out = m->actuator_outadr[i];
    if ((type != mjTRN_JOINT) || m->jnt_type[jnt] != mjJNT_SLIDE || m->actuator_gear[6 * out] != -1 ||
        m->actuator_actnum[i] != 0) {
      mju_warning("regen_mj.elemrd: actuator %d: needs joint= a slide joint, gear=\"-1\" and no actdim "
                  "(states live in plugin_state)", i);
      FAIL;
    }
    e->act[n] = i;
    e->qadr[n] = m->jnt_qposadr[jnt];
    e->dadr[n] = m->jnt_dofadr[jnt];
    n++;
  }
  return e;
#undef FAIL
}

static void elemrd_reset_state(const Elemrd* e, mjtNum* state) {
  for (int a = 0; a < e->nact; a++) {
    mjtNum* s = state + a * NSTATE;
    memset(s, 0, NSTATE * sizeof(mjtNum));
    for (int i = 0; i < NPARAM; i++) s[S_PARAM + i] = e->params[i];
    if (!e->nwk) s[S_WK_PEAK] = -1.0;  // no Wk configured (a peak of |a_w| is >= 0): no comfort sums
    if (e->energy) energy_reset(&e->en, energy_state(e, state, a));
  }
}

// The force MuJoCo applies: clamped to forcerange where forcelimited (engine_forward.c, mju_clip).
static inline double applied_force(const mjModel* m, int act, double force) {
  if (!m->actuator_forcelimited[act]) return force;
  const mjtNum* range = m->actuator_forcerange + 2 * act;
  return force < range[0] ? range[0] : (force > range[1] ? range[1] : force);
}

// Road height under the patch at step k (the tire's expression, road_height).
static double road_at(const Elemrd* e, const mjData* d, double step) {
  if (e->road_source != 2) return d->ctrl[e->road_ctrl];
  return road_height_at(&e->road, step, d->plugin_state[e->road_state]);
}

void elemrd_compute(const mjModel* m, mjData* d, int instance, int capability) {
  (void)capability;
  const Elemrd* e = (const Elemrd*)d->plugin_data[instance];
  mjtNum* state0 = d->plugin_state + m->plugin_stateadr[instance];
  // k = round(t / dt): the step (the road's timestep is the model's, road_height's k)
  double step = nearbyint(d->time / e->timestep);
  for (int a = 0; a < e->nact; a++) {
    int act = e->act[a];
    mjtNum* s = state0 + a * NSTATE;
    const mjtNum* p = s + S_PARAM;
    double x = d->qpos[e->qadr[a]];
    double v = d->qvel[e->dadr[a]];
    double zs = body_point(e, d->qpos, e->body_qpos);
    double zr = (e->road_source && (e->nbody || e->law == LAW_LQR)) ? road_at(e, d, step) : 0.0;
    double force;
    if (e->law == LAW_PASSIVE) {  // the ideal passive damper (output "force"): no ELEMRD
      force = p[0] * v;
      for (int i = 0; i < NPENDING; i++) s[S_PENDING + i] = 0.0;
      s[S_PENDING_HYSTERESIS] = 0.0;
      d->actuator_force[m->actuator_outadr[act]] = force;
      step_signals(e, s, step, x, v, applied_force(m, act, force), zs, zr, 0, NULL, 0.0);
      continue;
    }
    AtX g;
    at_x(e, x, &g);
    int layered = e->law > LAW_PASSIVE;
    // tanh(v / v_eps): the Bingham shape, and the layer's passive part (also with Bouc-Wen)
    double bingham = (!e->hysteretic || layered) ? tanh(v / e->v_eps) : 0.0;
    // the law's command [A]
    double command;
    if (e->law == LAW_CTRL) {
      command = d->ctrl[act];
    } else if (e->law == LAW_CONSTANT) {
      command = p[0];
    } else {
      double bv = body_point(e, d->qvel, e->body_dof);
      command = layer_current(e, law_desired(e, s, bv, v, x, zs, zr), v, &g, bingham);
    }
    // ElemrdDynamics.step: command, coil, yield force, then generator and force ("update, then use")
    double i_cmd = np_min(np_max(command, 0.0), e->max_current);
    double i_coil;
    if (e->coil_mode == 2) {
      double prev = s[S_COIL];
      double change = e->a_drv * (i_cmd - prev);
      change = np_min(np_max(change, (-e->coil_ceiling - prev) * e->b_c), (e->coil_ceiling - prev) * e->b_c);
      i_coil = prev + change;
    } else if (e->coil_mode == 1) {
      i_coil = s[S_COIL] + e->a_drv * (i_cmd - s[S_COIL]);
    } else {
      i_coil = i_cmd;
    }
    // The self-powered loop (EnergyChain): winding through the bridge into the store, then the
    // driver's coil current capped by what the store can give.
    double ke_loop = 0.0, i_loop = 0.0;
    mjtNum* en = NULL;
    if (e->energy) {
      double delivered;
      en = energy_state(e, state0, a);
      ke_loop = g.emf;  // ke(x)
      i_loop = energy_harvest(&e->en, en, ke_loop * v, e->timestep, &delivered);
      i_coil = energy_supply(&e->en, en, s[S_COIL], i_coil, delivered, e->timestep);
    }
    double target = interp(i_coil, &e->c1);
    double y = e->mr_lag ? s[S_YIELD] + e->a_mr * (target - s[S_YIELD]) : target;
    // Bouc-Wen: w stepped over the step's displacement v dt first (ElemrdDynamics._force_hysteretic)
    double w = e->hysteretic ? bouc_wen_step(s[S_HYSTERESIS], v * e->timestep, e->bw_yield_displacement, e->bw_a)
                             : 0.0;
    double shape = e->hysteretic ? w : bingham;
    double i_gen = 0.0;  // a state only when inductive (as in ElemrdDynamics)
    if (e->energy) {  // the step-mean current of the bridge (ElemrdDynamics._step_self_powered)
      i_gen = i_loop;
      force = e->c0 * v + ke_loop * i_gen + y * shape + g.cog;
    } else if (e->inductive) {
      i_gen = s[S_GENERATOR] + e->a_g * (g.emf * v * e->inv_circuit - s[S_GENERATOR]);
      force = e->c0 * v + g.emf * i_gen + y * shape + g.cog;
    } else {
      // elemrd.py Elemrd.force without generator current: ((C0 + G(x)) v) + y shape + Fc(x)
      force = g.damping * v + y * shape + g.cog;
    }
    s[S_PENDING_HYSTERESIS] = w;
    s[S_PENDING + 0] = i_cmd;
    s[S_PENDING + 1] = i_coil;
    s[S_PENDING + 2] = y;
    s[S_PENDING + 3] = i_gen;
    if (e->law == LAW_CTRL || e->law == LAW_CONSTANT) s[S_PENDING + 4] = s[S_INTEGRAL];
    d->actuator_force[m->actuator_outadr[act]] = force;
    step_signals(e, s, step, x, v, applied_force(m, act, force), zs, zr, 1, &g, shape);
    if (en) s[S_STEP_PLOAD] = en[E_SIGNAL + G_LOAD];  // the converter's input Ra q2 / dt
  }
}

// After the step's integration: commit step n's states, record its body acceleration, pass it
// through Wk (scipy.signal.sosfilt's direct form II transposed, operation for operation) and add
// step n's signals to the sums if it counts.
void elemrd_advance(const mjModel* m, mjData* d, int instance) {
  const Elemrd* e = (const Elemrd*)d->plugin_data[instance];
  mjtNum* state0 = d->plugin_state + m->plugin_stateadr[instance];
  for (int a = 0; a < e->nact; a++) {
    mjtNum* s = state0 + a * NSTATE;
    if (e->energy) energy_advance(energy_state(e, state0, a), s[S_STEP_ACTIVE] != 0, s[S_COIL]);
    for (int i = 0; i < NPENDING; i++) s[S_COMMAND + i] = s[S_PENDING + i];
    s[S_HYSTERESIS] = s[S_PENDING_HYSTERESIS];
    double sma = body_point(e, d->qacc, e->body_dof);
    s[S_ACCEL] = sma;
    for (int i = 0; i < e->nbody; i++) s[S_BODY_ACCEL + i] = d->qacc[e->body_dof[i]];
    sums_add(e, s, m, d, a, sma);
  }
}

int elemrd_init(const mjModel* m, mjData* d, int instance) {
  Elemrd* e = elemrd_create(m, instance);
  if (!e) return -1;
  d->plugin_data[instance] = (uintptr_t)e;
  elemrd_reset_state(e, d->plugin_state + m->plugin_stateadr[instance]);
  return 0;
}

void elemrd_destroy(mjData* d, int instance) {
  elemrd_free((Elemrd*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

void elemrd_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  (void)m;
  (void)instance;
  elemrd_reset_state((const Elemrd*)plugin_data, plugin_state);
}
