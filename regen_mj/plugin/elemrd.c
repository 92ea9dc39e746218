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

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#ifndef REGEN_MJ_MUJOCO_VERSION
#define REGEN_MJ_MUJOCO_VERSION "unknown"
#endif

// The mujoco version this library was compiled against (read by regen_mj before loading).
const char* regen_mj_plugin_mujoco_version(void) { return REGEN_MJ_MUJOCO_VERSION; }

//---------------------------------- state layout (per ELEMRD actuator) ----------------------------

#define NPARAM 5   // per-simulation law parameters (regen_mj/plugin/laws.py NativeLaw)
#define MAXBODY 3  // body joints a body point combines (the full car: heave, pitch, roll)
#define NPENDING 5 // the committed states S_COMMAND..S_INTEGRAL, copied before commit
#define MAXWK 4    // Wk second-order sections (S_WK holds 2 MAXWK numbers)
enum {
  S_PARAM = 0,            // [0, NPARAM): the law's parameters, set by reset from config "params"
  S_COMMAND = NPARAM,     // I_cmd,n: commanded coil current, clipped to [0, I_max] [A]
  S_COIL,                 // I_c,n: coil current [A]
  S_YIELD,                // y_n: MR yield force [N]
  S_GENERATOR,            // i_n: generator current [A]
  S_INTEGRAL,             // z_I,n: the PID's leaky integral of the body velocity [m]
  S_ACCEL,                // body acceleration zs'' of the last step (qacc) [m/s^2]
  S_PENDING,              // [S_PENDING, +NPENDING): step n's S_COMMAND..S_INTEGRAL before commit
  S_STEP = S_PENDING + NPENDING, // step n's metric signals, added to the sums by advance:
  S_STEP_ACTIVE = S_STEP, //   1 if step n counts (n >= metric_start_step)
  S_STEP_DTL,             //   Kt (zs - x - zr) [N]
  S_STEP_SWS,             //   x [m]
  S_STEP_PDIS,            //   F v [W]
  S_STEP_PGEN,            //   e i = Fe v [W]
  S_STEP_PLOAD,           //   i^2 Ra [W]
  S_STEP_FA,              //   Fa = y tanh(v / v_eps) [N]
  S_STEP_FE,              //   Fe [N]
  S_STEP_PCOIL,           //   I_c^2 R_c [W]
  S_SUM,                  // running sums over the counted steps (regen_mj/metrics.py, in C):
  S_SUM_N = S_SUM,        //   steps counted
  S_SUM_SMA2, S_SUM_DTL2, S_SUM_SWS2, S_SUM_PDIS, S_SUM_PGEN, S_SUM_PGEN2, S_SUM_PLOAD,
  S_SUM_PLOAD2, S_SUM_FA2, S_SUM_FE2, S_SUM_PCOIL,
  S_PEAK_SWS, S_PEAK_PGEN, S_PEAK_PLOAD,  // max |x|, max e i, max i^2 Ra (from 0)
  S_BODY_ACCEL,           // [S_BODY_ACCEL, +MAXBODY): qacc of each body joint in the last step
  S_HYSTERESIS = S_BODY_ACCEL + MAXBODY,  // w_n: Bouc-Wen state of the MR law (mr_model "bouc-wen"; else 0) [-]
  S_PENDING_HYSTERESIS,   // step n's w before commit
  S_WK,                   // [S_WK, +2 MAXWK): the ISO 2631-1 Wk filter's state, section by section
                          //   (scipy.signal.sosfilt's zi), run on the body acceleration from step 0
  S_WK_SUM2 = S_WK + 2 * MAXWK,  // over the counted steps: sum a_w^2, sum a_w^4, max |a_w| (comfort.py)
  S_WK_SUM4,
  S_WK_PEAK,
  S_COUNT_SWS,            // counted steps with |x| > stroke_limit (metrics.py's regime fractions),
  S_COUNT_LIFT,           //   with DTL >= static_load,
  S_COUNT_SAT,            //   with |actuator force| >= the actuator's forcerange (MuJoCo clamps there)
  NSTATE
};

// The self-powered loop's states (regen_mj/energy.py EnergyChain; only with config store_capacitance):
// NENERGY numbers per actuator, after the NSTATE blocks of all the instance's actuators, so a
// vehicle without the loop keeps its NSTATE-wide state (and its per-step cost) unchanged.
#define NTERM 12    // energy.py TERMS
#define NSIGNAL 8   // energy.py SIGNALS
enum {
  E_WINDING = 0,          // winding current i at the end of the step [A]
  E_STORE,                // store energy W [J]
  E_CARRY,                // W's Kahan compensation [J]
  E_MET,                  // 1 if the last step met the coil demand (reset: 1)
  E_PENDING,              // [E_PENDING, +4): step n's E_WINDING..E_MET before commit
  E_TERM = E_PENDING + 4, // step n's terms (energy.py TERMS order) [J], demand_met, shortfall_start
  E_SIGNAL = E_TERM + NTERM,     // step n's signals (energy.py SIGNALS order)
  E_SUM = E_SIGNAL + NSIGNAL,    // the terms summed over the counted steps (compensated)
  E_SUM_CARRY = E_SUM + NTERM,   // their Kahan compensations
  E_START = E_SUM_CARRY + NTERM, // W, its carry, winding and coil current before the first counted step
  E_STARTED = E_START + 4,       // 1 once a step was counted
  E_STORE_LOW,            // lowest store voltage after a counted step [V]
  NENERGY
};
enum { T_GENERATED, T_COPPER, T_RECTIFIER, T_CONVERTER_INPUT, T_CONVERTER_LOSS, T_COIL, T_DRIVER,
       T_ESR, T_LEAKAGE, T_DUMPED, T_MET, T_SHORTFALL };
enum { G_VOLTAGE, G_STORE_CURRENT, G_RECTIFIED, G_DEMAND, G_MET, G_LOAD, G_COPPER, G_DELIVERED };

typedef enum {
  LAW_CTRL, LAW_CONSTANT, LAW_PASSIVE, LAW_SKYHOOK, LAW_GROUNDHOOK, LAW_HYBRID, LAW_LQR, LAW_PID
} Law;
static const char* kLawNames[] = {"current", "constant", "passive", "skyhook", "groundhook", "hybrid",
                                  "lqr", "pid"};
#define NLAW 8

//---------------------------------- the layout, exported ----------------------------------------
// regen_mj reads every state offset and size from this table at import (regen_mj.plugin.layout),
// so no offset is typed twice; a name Python asks for that is not here fails at import.
typedef struct { const char* name; int value; } LayoutEntry;
#define ENTRY(x) {#x, x}
static const LayoutEntry kLayout[] = {
  ENTRY(NPARAM), ENTRY(S_PARAM), ENTRY(S_COMMAND), ENTRY(S_COIL), ENTRY(S_YIELD), ENTRY(S_GENERATOR),
  ENTRY(S_INTEGRAL), ENTRY(S_ACCEL), ENTRY(S_PENDING), ENTRY(NPENDING), ENTRY(S_STEP), ENTRY(S_STEP_ACTIVE),
  ENTRY(S_STEP_DTL), ENTRY(S_STEP_SWS), ENTRY(S_STEP_PDIS), ENTRY(S_STEP_PGEN), ENTRY(S_STEP_PLOAD),
  ENTRY(S_STEP_FA), ENTRY(S_STEP_FE), ENTRY(S_STEP_PCOIL), ENTRY(S_SUM), ENTRY(S_SUM_N), ENTRY(S_SUM_SMA2),
  ENTRY(S_SUM_DTL2), ENTRY(S_SUM_SWS2), ENTRY(S_SUM_PDIS), ENTRY(S_SUM_PGEN), ENTRY(S_SUM_PGEN2),
  ENTRY(S_SUM_PLOAD), ENTRY(S_SUM_PLOAD2), ENTRY(S_SUM_FA2), ENTRY(S_SUM_FE2), ENTRY(S_SUM_PCOIL),
  ENTRY(S_PEAK_SWS), ENTRY(S_PEAK_PGEN), ENTRY(S_PEAK_PLOAD), ENTRY(S_BODY_ACCEL), ENTRY(MAXBODY),
  ENTRY(S_HYSTERESIS), ENTRY(S_PENDING_HYSTERESIS), ENTRY(S_WK), ENTRY(MAXWK), ENTRY(S_WK_SUM2),
  ENTRY(S_WK_SUM4), ENTRY(S_WK_PEAK), ENTRY(S_COUNT_SWS), ENTRY(S_COUNT_LIFT), ENTRY(S_COUNT_SAT),
  ENTRY(NSTATE), ENTRY(NTERM), ENTRY(NSIGNAL), ENTRY(E_WINDING), ENTRY(E_STORE), ENTRY(E_CARRY),
  ENTRY(E_MET), ENTRY(E_PENDING), ENTRY(E_TERM), ENTRY(E_SIGNAL), ENTRY(E_SUM), ENTRY(E_SUM_CARRY),
  ENTRY(E_START), ENTRY(E_STARTED), ENTRY(E_STORE_LOW), ENTRY(NENERGY), ENTRY(NLAW),
};
#undef ENTRY

// The number of layout entries; entry i's name and value; law i's name (the config "law").
int regen_mj_plugin_layout_size(void) { return (int)(sizeof(kLayout) / sizeof(kLayout[0])); }
const char* regen_mj_plugin_layout_name(int i) { return kLayout[i].name; }
int regen_mj_plugin_layout_value(int i) { return kLayout[i].value; }
const char* regen_mj_plugin_law_name(int i) { return kLawNames[i]; }

//---------------------------------- helpers --------------------------------------------------------

typedef struct {
  int n;
  double* x;
  double* y;
} Table;

// np.interp(x, xp, fp) for one x, strictly increasing xp (numpy/core/src/multiarray/compiled_base.c).
static double interp(double x, const Table* t) {
  const double* xp = t->x;
  const double* fp = t->y;
  int n = t->n;
  if (isnan(x)) return x;
  if (x < xp[0]) return fp[0];
  if (x >= xp[n - 1]) return fp[n - 1];  // x > last: right value; x == last: fp[n-1]
  int lo = 0, hi = n - 1;  // invariant xp[lo] <= x < xp[hi]
  while (hi - lo > 1) {
    int mid = (lo + hi) / 2;
    if (x >= xp[mid]) lo = mid; else hi = mid;
  }
  if (xp[lo] == x) return fp[lo];
  double slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo]);
  double r = slope * (x - xp[lo]) + fp[lo];
  if (isnan(r)) {
    r = slope * (x - xp[lo + 1]) + fp[lo + 1];
    if (isnan(r) && fp[lo] == fp[lo + 1]) r = fp[lo];
  }
  return r;
}

// np.maximum / np.minimum: NaN propagates.
static inline double np_max(double a, double b) { return (isnan(a) || a >= b) ? a : b; }
static inline double np_min(double a, double b) { return (isnan(a) || a <= b) ? a : b; }

static const char* config(const mjModel* m, int instance, const char* key) {
  const char* v = mj_getPluginConfig(m, instance, key);
  return (v && v[0]) ? v : NULL;
}

// A number ("inf" allowed only where allow_inf); 0 on success, -1 with a warning.
static int read_number(const mjModel* m, int instance, const char* key, double fallback, int required,
                       int allow_inf, double* out) {
  const char* v = config(m, instance, key);
  if (!v) {
    if (required) {
      mju_warning("regen_mj.elemrd: config key '%s' is required", key);
      return -1;
    }
    *out = fallback;
    return 0;
  }
  char* end;
  double x = strtod(v, &end);
  while (*end == ' ') end++;
  if (end == v || *end != '\0' || isnan(x) || (isinf(x) && !(allow_inf && x > 0))) {
    mju_warning("regen_mj: config %s = '%s': accepted is one finite number%s", key, v,
                allow_inf ? " or inf" : "");
    return -1;
  }
  *out = x;
  return 0;
}

// A whitespace-separated list of finite numbers; returns its length (>= 0) or -1.
static int read_list(const mjModel* m, int instance, const char* key, double** out) {
  *out = NULL;
  const char* v = config(m, instance, key);
  if (!v) return 0;
  int cap = 16, n = 0;
  double* a = (double*)malloc(cap * sizeof(double));
  const char* p = v;
  for (;;) {
    while (*p == ' ' || *p == '\t' || *p == '\n' || *p == ',') p++;
    if (!*p) break;
    char* end;
    double x = strtod(p, &end);
    if (end == p || !isfinite(x)) {
      mju_warning("regen_mj: config %s: '%.40s' is not a finite number", key, p);
      free(a);
      return -1;
    }
    if (n == cap) {
      cap *= 2;
      a = (double*)realloc(a, cap * sizeof(double));
    }
    a[n++] = x;
    p = end;
  }
  *out = a;
  return n;
}

static int strictly_increasing(const double* x, int n) {
  for (int i = 1; i < n; i++) if (!(x[i] > x[i - 1])) return 0;
  return 1;
}

//---------------------------------- road (shared by both plugins) --------------------------------

// The road profile of the model: numeric field data = [start, spacing, nx, nroads, heights...]
// with heights road-major (nroads x nx); road r of simulation is chosen by the tire's plugin state.
typedef struct {
  int nx, nroads;
  double start, spacing, speed, timestep, offset;  // offset: how far ahead of x = u t it reads [m]
  const double* heights;  // into m->numeric_data (the model outlives every mjData)
} Road;

static int road_parse(const mjModel* m, int instance, Road* road) {
  const char* name = config(m, instance, "road");
  if (!name) {
    mju_warning("regen_mj.tire: config key 'road' (name of the numeric holding the profile) is required");
    return -1;
  }
  int id = mj_name2id(m, mjOBJ_NUMERIC, name);
  if (id < 0) {
    mju_warning("regen_mj.tire: config road = '%s': the model has no numeric of that name", name);
    return -1;
  }
  const double* data = m->numeric_data + m->numeric_adr[id];
  int size = m->numeric_size[id];
  if (size < 6) {
    mju_warning("regen_mj.tire: numeric '%s' has %d values; need [start, spacing, nx, nroads, heights]", name, size);
    return -1;
  }
  road->start = data[0];
  road->spacing = data[1];
  road->nx = (int)data[2];
  road->nroads = (int)data[3];
  if (!(road->spacing > 0) || road->nx < 2 || road->nroads < 1 || (double)road->nx != data[2] ||
      (double)road->nroads != data[3] || size != 4 + road->nx * road->nroads) {
    mju_warning("regen_mj.tire: numeric '%s': header [start, spacing, nx, nroads] = [%g, %g, %g, %g] does "
                "not match its %d values", name, data[0], data[1], data[2], data[3], size);
    return -1;
  }
  road->heights = data + 4;
  if (!isfinite(road->start)) {
    mju_warning("regen_mj.tire: numeric '%s': start = %g must be finite", name, road->start);
    return -1;
  }
  for (int i = 0; i < road->nx * road->nroads; i++) {
    if (!isfinite(road->heights[i])) {
      mju_warning("regen_mj.tire: numeric '%s': height %d = %g must be finite", name, i, road->heights[i]);
      return -1;
    }
  }
  road->timestep = m->opt.timestep;
  if (read_number(m, instance, "speed", 0, 1, 0, &road->speed)) return -1;
  if (!(road->speed > 0) || !isfinite(road->speed)) {  // the car drives forward along the road
    mju_warning("regen_mj.tire: config speed = %g [m/s]: accepted range is finite and > 0", road->speed);
    return -1;
  }
  if (read_number(m, instance, "offset", 0, 0, 0, &road->offset)) return -1;
  return 0;
}

// Road height under the patch at step k = round(t / dt), x = u k dt (+ offset): the expression of
// regen_mj/rollout.py road_heights (u * k * dt, then linear interpolation on the grid), one for one.
static double road_height_at(const Road* road, double k, double road_index) {
  int r = (int)road_index;
  if (r < 0) r = 0;
  if (r >= road->nroads) r = road->nroads - 1;
  const double* h = road->heights + (size_t)r * road->nx;
  double position = road->speed * k * road->timestep;
  if (road->offset != 0) position = position + road->offset;
  double grid = (position - road->start) / road->spacing;
  long j = (long)grid;
  if (j > road->nx - 2) j = road->nx - 2;
  if (j < 0) j = 0;
  double w = grid - (double)j;
  if (w < 0) w = 0;  // before the road's start and past its end the end heights hold (the python
  if (w > 1) w = 1;  // engine refuses such runs; a plain-MuJoCo user gets a flat road, not a ramp)
  return h[j] * (1.0 - w) + h[j + 1] * w;
}

static double road_height(const Road* road, const mjData* d, double road_index) {
  return road_height_at(road, nearbyint(d->time / road->timestep), road_index);
}

//---------------------------------- the ELEMRD plugin ----------------------------------------------

// The self-powered loop's parsed config (EnergyChain.__init__'s numbers, from the same parameters).
typedef struct {
  int open;                // Ra = inf: nothing flows
  double r0, ra, r, tau, inductance, drop, eta_c, eta_d, esr, capacitance;
  double floor, ceiling, initial, leak_factor, coil_r, half_l, coil_quadratic;
} Energy;

typedef struct {
  // force law
  double c0, v_eps, inv_v_eps, circuit, inv_circuit, em_gain, max_current, max_yield;
  Table c1;       // currents [A] -> yield forces [N]
  Table inverse;  // strictly increasing forces -> smallest current (semiactive.py's inverse)
  int tabular;    // ke(x), Fc(x) from tables (else cosine ke, sinusoidal cogging)
  Table ke, fc;   // tables share x
  double ke_peak, ke_wavenumber, ke_wavenumber2, em_gain_half, damping_mean, cog_peak, cog_wavenumber;
  // dynamics (docs/elemrd.md "Damper dynamics"; all off: the paper's instantaneous law)
  int coil_mode;  // 0: I_c = I_cmd; 1: first order (tau_drv); 2: voltage-limited driver (L_c > 0)
  double a_drv, b_c, coil_ceiling;
  int mr_lag;
  double a_mr;
  int inductive;
  double a_g;
  // MR law: Bingham y tanh(v / v_eps), or Bouc-Wen y w (elemrd.py bouc_wen_step; docs/elemrd.md)
  int hysteretic;
  double bw_yield_displacement, bw_a;  // x_y [m], a = beta_hat - gamma_hat = 2 beta_ratio - 1
  // law
  Law law;
  int saturate;
  double params[NPARAM];
  int nbody;                 // body joints (laws that observe the body): the point above the strut
  int body_qpos[MAXBODY], body_dof[MAXBODY];  // is q0 + w1 q1 + w2 q2 (one joint: q0 itself)
  double body_weight[MAXBODY];
  int road_source;           // 0: none, 1: ctrl of an actuator, 2: a regen_mj.tire instance
  int road_ctrl;
  Road road;
  int road_state;            // plugin_state address of that tire's road index
  double tire_stiffness;     // Kt for the dynamic tire load (0: no tire named)
  double load_resistance, coil_power_resistance, load_share;
  double metric_start;       // first step whose signals enter the sums
  int nwk;                   // Wk sections (config wk_sos: 6 numbers a section, scipy's sos rows; 0: none)
  double wk[6 * MAXWK];
  double stroke_limit, static_load;  // the regime counts' bounds [m], [N] (default inf: never counted)
  double timestep;
  int energy;                // the self-powered loop runs (config store_capacitance given)
  Energy en;
  // actuators of this instance
  int nact;
  int* act;
  int* qadr;
  int* dadr;
} Elemrd;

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

static int elemrd_nstate(const mjModel* m, int instance) {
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

// 1 - exp(-dt / tau), as elemrd.py's _step_factor (-expm1), 1 for tau = 0
static double step_factor(double dt, double tau) { return tau == 0 ? 1.0 : -expm1(-dt / tau); }

//---------------------------------- the self-powered loop (regen_mj/energy.py) ---------------------
//
// EnergyChain, one strut, operation for operation (same operands, same order): the winding through
// the diode bridge solved exactly over the step (harvest), the converter's resistor emulation at Ra,
// the driver's coil current capped by what the store can give (supply), the store's compensated
// update, and the accounts (terms summed with Kahan's compensation in advance). docs/energy.md
// has the circuit; every number comes from the config (the vehicle file's [elemrd.energy]).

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

static int energy_parse(const mjModel* m, int instance, Energy* c, double r0, double ra, double winding_l,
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

static void energy_reset(const Energy* c, mjtNum* en) {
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
static double energy_harvest(const Energy* c, mjtNum* en, double emf, double dt, double* delivered) {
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
static double energy_supply(const Energy* c, mjtNum* en, double previous, double demand, double delivered,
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
static void energy_advance(mjtNum* en, int counted, double coil_before) {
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

// The loop's states of actuator a (after the instance's NSTATE blocks); only with e->energy.
static inline mjtNum* energy_state(const Elemrd* e, mjtNum* state0, int a) {
  return state0 + e->nact * NSTATE + a * NENERGY;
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

// The body point above the strut from a qpos, qvel or qacc vector: q0 + w1 q1 + w2 q2, left to
// right (regen_mj.rollout.CornerMap: the same operations, so the same bits); 0 without a body.
static inline double body_point(const Elemrd* e, const mjtNum* q, const int* adr) {
  if (!e->nbody) return 0.0;
  double z = q[adr[0]];
  for (int i = 1; i < e->nbody; i++) z = z + e->body_weight[i] * q[adr[i]];
  return z;
}

// What the law, the force and the step signals read of the position x (each computed once a step,
// the operands and operations of elemrd.py: the same bits as computing them where they are used).
typedef struct {
  double emf;      // ke(x) [V s/m]
  double damping;  // C0 + G(x) = C0 + ke(x)^2 / (Ra + R0) [N s/m]
  double cog;      // Fc(x) [N]
  double ke2;      // tables: ke(x) ke(x); analytic: cos(pi x / half period)^2 (step_signals' Fe)
} AtX;

static inline void at_x(const Elemrd* e, double x, AtX* g) {
  if (e->tabular) {
    double ke = interp(x, &e->ke);
    g->emf = ke;
    g->damping = e->c0 + e->inv_circuit * ke * ke;
    g->cog = interp(x, &e->fc);
    g->ke2 = ke * ke;
  } else {
    double c = cos(e->ke_wavenumber * x);
    g->emf = e->ke_peak * c;
    g->damping = e->c0 + e->em_gain * c * c;
    g->cog = e->cog_peak * sin(e->cog_wavenumber * x);
    g->ke2 = c * c;
  }
}

// SemiActiveLayer.current: the coil current that realises `desired` [N] as far as it can.
// Fa_ideal = F - (F0 + Fe + Fc): semiactive.py takes the passive part from the law at y = 0
// (the steady force with y = 0: damping v + 0 tanh(v / v_eps) + Fc, `bingham` = tanh(v / v_eps)).
static double layer_current(const Elemrd* e, double desired, double v, const AtX* g, double bingham) {
  double a = desired - (g->damping * v + 0.0 * bingham + g->cog);
  double t = tanh(v * e->inv_v_eps);
  double c1 = a * t;
  c1 = (c1 > 0.0) ? a / t : 0.0;
  if (e->saturate) c1 = np_min(c1, e->max_yield);
  else if (c1 > e->max_yield) c1 = 0.0;
  return interp(c1, &e->inverse);
}

// Step n's metric signals (regen_mj/rollout.py _electrical without a log, and its DTL), into
// the S_STEP slots; the pending states (coil current, yield force, generator current) are set.
// `zr`: the road under the patch (read only with a road source and a body).
static void step_signals(const Elemrd* e, mjtNum* s, double step, double x, double v, double force,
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

static void elemrd_compute(const mjModel* m, mjData* d, int instance, int capability) {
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
      command = layer_current(e, desired, v, &g, bingham);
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
static void elemrd_advance(const mjModel* m, mjData* d, int instance) {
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
      s[S_COUNT_SAT] += fabs(d->actuator_force[m->actuator_outadr[e->act[a]]]) >=
                        m->actuator_forcerange[2 * e->act[a] + 1];
    }
  }
}

static int elemrd_init(const mjModel* m, mjData* d, int instance) {
  Elemrd* e = elemrd_create(m, instance);
  if (!e) return -1;
  d->plugin_data[instance] = (uintptr_t)e;
  elemrd_reset_state(e, d->plugin_state + m->plugin_stateadr[instance]);
  return 0;
}

static void elemrd_destroy(mjData* d, int instance) {
  elemrd_free((Elemrd*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void elemrd_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  (void)m;
  (void)instance;
  elemrd_reset_state((const Elemrd*)plugin_data, plugin_state);
}


//---------------------------------- the tire plugin ------------------------------------------------

// Tire: force = Kt zr + (-Kt z_patch), clamped to >= 0 by the actuator's forcerange (lift-off):
// the numpy engine's general actuator gain*ctrl + bias with ctrl = zr, evaluated the same way.
typedef struct {
  Road road;
  double stiffness, bias;  // Kt [N/m]; the affine bias's constant [N] (the full car's hub-to-patch drop)
  int nact;
  int act[8];
} Tire;

static int tire_nstate(const mjModel* m, int instance) {  // the road index
  (void)m;
  (void)instance;
  return 1;
}

static Tire* tire_create(const mjModel* m, int instance) {
  Tire* t = (Tire*)calloc(1, sizeof(Tire));
  if (road_parse(m, instance, &t->road) ||
      read_number(m, instance, "stiffness", 0, 1, 0, &t->stiffness) || !(t->stiffness > 0) ||
      read_number(m, instance, "bias", 0, 0, 0, &t->bias)) {
    mju_warning("regen_mj.tire: needs road, speed, stiffness > 0 [N/m] and a finite bias [N] (default 0)");
    free(t);
    return NULL;
  }
  for (int i = 0; i < m->nu; i++) {
    if (m->actuator_plugin[i] != instance) continue;
    const mjtNum* gear = m->actuator_gear + 6 * m->actuator_outadr[i];
    if (m->actuator_trntype[i] != mjTRN_SITE || gear[0] != 0 || gear[1] != 0 || gear[2] != 1 ||
        gear[3] != 0 || gear[4] != 0 || gear[5] != 0 || t->nact == 8) {
      mju_warning("regen_mj.tire: actuator %d: needs site= the contact patch and gear=\"0 0 1 0 0 0\" "
                  "(at most 8 actuators an instance)", i);
      free(t);
      return NULL;
    }
    t->act[t->nact++] = i;
  }
  if (!t->nact) {
    mju_warning("regen_mj.tire: no actuator uses instance %d", instance);
    free(t);
    return NULL;
  }
  return t;
}

static void tire_compute(const mjModel* m, mjData* d, int instance, int capability) {
  (void)capability;
  const Tire* t = (const Tire*)d->plugin_data[instance];
  double zr = road_height(&t->road, d, d->plugin_state[m->plugin_stateadr[instance]]);
  for (int a = 0; a < t->nact; a++) {
    int act = t->act[a];
    int out = m->actuator_outadr[act];
    // The site's height in the world: with a refsite (set through MjSpec: the MJCF schema has
    // no refsite on a plugin actuator) MuJoCo's own transmission length, as the general
    // actuator's; without one, the site's world z (the quarter car: a refsite at the origin).
    double length = m->actuator_trnid[2 * act + 1] >= 0 ? d->actuator_length[act]
                                                         : d->site_xpos[3 * m->actuator_trnid[2 * act] + 2];
    double force = t->stiffness * zr;
    double bias = t->bias + (-t->stiffness) * length + 0.0;
    force += bias;
    d->actuator_force[out] = force;  // MuJoCo then clamps it to forcerange (lift-off)
  }
}

static int tire_init(const mjModel* m, mjData* d, int instance) {
  Tire* t = tire_create(m, instance);
  if (!t) return -1;
  d->plugin_data[instance] = (uintptr_t)t;
  d->plugin_state[m->plugin_stateadr[instance]] = 0.0;
  return 0;
}

static void tire_destroy(mjData* d, int instance) {
  free((Tire*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void tire_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  (void)m;
  (void)plugin_data;
  (void)instance;
  plugin_state[0] = 0.0;
}


//---------------------------------- registration ---------------------------------------------------

static const char* kElemrdAttributes[] = {
  "c0", "yield_current", "yield_force", "max_current", "v_eps", "ra", "r0",
  "ke_peak", "ke_half_period", "cogging_peak", "slot_pitch", "table_x", "table_ke", "table_fc",
  "tau_drv", "coil_inductance", "coil_resistance", "supply_voltage", "tau_mr", "winding_inductance",
  "law", "params", "saturate", "body_joint", "body_weight", "tire", "metric_start_step",
  "mr_model", "bw_yield_displacement", "bw_beta_ratio", "wk_sos", "stroke_limit", "static_load",
  "rectifier_forward_voltage", "converter_efficiency", "driver_efficiency", "store_capacitance", "store_esr",
  "store_leakage_resistance", "store_voltage_min", "store_voltage_max", "store_initial_voltage",
};
static const char* kTireAttributes[] = {"stiffness", "road", "speed", "offset", "bias"};

mjPLUGIN_LIB_INIT(regen_mj) {
  mjpPlugin p;
  mjp_defaultPlugin(&p);
  p.name = "regen_mj.elemrd";
  p.capabilityflags |= mjPLUGIN_ACTUATOR;
  p.nattribute = sizeof(kElemrdAttributes) / sizeof(kElemrdAttributes[0]);
  p.attributes = kElemrdAttributes;
  p.nstate = elemrd_nstate;
  p.init = elemrd_init;
  p.destroy = elemrd_destroy;
  p.reset = elemrd_reset;
  p.compute = elemrd_compute;
  p.advance = elemrd_advance;
  mjp_registerPlugin(&p);

  mjpPlugin t;
  mjp_defaultPlugin(&t);
  t.name = "regen_mj.tire";
  t.capabilityflags |= mjPLUGIN_ACTUATOR;
  t.nattribute = sizeof(kTireAttributes) / sizeof(kTireAttributes[0]);
  t.attributes = kTireAttributes;
  t.nstate = tire_nstate;
  t.init = tire_init;
  t.destroy = tire_destroy;
  t.reset = tire_reset;
  t.compute = tire_compute;
  mjp_registerPlugin(&t);
}
