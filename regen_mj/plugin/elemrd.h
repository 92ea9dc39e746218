// The ELEMRD plugin's parsed config and what its parts share (elemrd.c the damper law and its
// dynamics, laws.c the control laws and the clipping layer, sums.c the step signals and running
// sums, energy.c the self-powered loop).
#ifndef REGEN_MJ_ELEMRD_H
#define REGEN_MJ_ELEMRD_H

#include <math.h>

#include <mujoco/mujoco.h>

#include "config.h"
#include "energy.h"
#include "layout.h"
#include "road.h"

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


// The loop's states of actuator a (after the instance's NSTATE blocks); only with e->energy.
static inline mjtNum* energy_state(const Elemrd* e, mjtNum* state0, int a) {
  return state0 + e->nact * NSTATE + a * NENERGY;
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

// laws.c: the law's desired force [N] at this step (pending integral into s), and the clipping
// layer's current for it [A].
double law_desired(const Elemrd* e, mjtNum* s, double bv, double v, double x, double zs, double zr);
double layer_current(const Elemrd* e, double desired, double v, const AtX* g, double bingham);
// sums.c: step n's metric signals into the S_STEP slots, and (after the step) the Wk filter and
// the running sums of actuator `act` with body acceleration `sma`.
void step_signals(const Elemrd* e, mjtNum* s, double step, double x, double v, double force,
                  double zs, double zr, int elemrd, const AtX* g, double shape);
void sums_add(const Elemrd* e, mjtNum* s, const mjModel* m, const mjData* d, int act, double sma);

// elemrd.c: the plugin's callbacks (register.c registers them).
int elemrd_nstate(const mjModel* m, int instance);
int elemrd_init(const mjModel* m, mjData* d, int instance);
void elemrd_destroy(mjData* d, int instance);
void elemrd_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance);
void elemrd_compute(const mjModel* m, mjData* d, int instance, int capability);
void elemrd_advance(const mjModel* m, mjData* d, int instance);

#endif
