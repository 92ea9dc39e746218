// The self-powered loop (regen_mj/energy.py EnergyChain), one strut, in the ELEMRD plugin.
#ifndef REGEN_MJ_ENERGY_H
#define REGEN_MJ_ENERGY_H

#include <math.h>

#include <mujoco/mujoco.h>

// The self-powered loop's parsed config (EnergyChain.__init__'s numbers, from the same parameters).
typedef struct {
  int open;                // Ra = inf: nothing flows
  double r0, ra, r, tau, inductance, drop, eta_c, eta_d, esr, capacitance;
  double floor, ceiling, initial, leak_factor, coil_r, half_l, coil_quadratic;
} Energy;

// 1 - exp(-dt / tau), as elemrd.py's _step_factor (-expm1), 1 for tau = 0
static inline double step_factor(double dt, double tau) { return tau == 0 ? 1.0 : -expm1(-dt / tau); }


int energy_parse(const mjModel* m, int instance, Energy* c, double r0, double ra, double winding_l,
                 double coil_r, double coil_l, double dt);
void energy_reset(const Energy* c, mjtNum* en);
// The winding through the bridge over one step: the step-mean current [A]; `delivered` [J].
double energy_harvest(const Energy* c, mjtNum* en, double emf, double dt, double* delivered);
// The coil current the store can give this step [A] (the driver's demand capped).
double energy_supply(const Energy* c, mjtNum* en, double previous, double demand, double delivered, double dt);
void energy_advance(mjtNum* en, int counted, double coil_before);

#endif
