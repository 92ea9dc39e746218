// The tire plugin regen_mj.tire: the spring Kt (zr - z_patch), pushing only, with zr read from
// the road stored in the model (road.h).

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "config.h"
#include "road.h"
#include "tire.h"

// Tire: force = Kt zr + (-Kt z_patch), clamped to >= 0 by the actuator's forcerange (lift-off):
// the numpy engine's general actuator gain*ctrl + bias with ctrl = zr, evaluated the same way.
typedef struct {
  Road road;
  double stiffness, bias;  // Kt [N/m]; the affine bias's constant [N] (the full car's hub-to-patch drop)
  int nact;
  int act[8];
} Tire;

int tire_nstate(const mjModel* m, int instance) {  // the road index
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

void tire_compute(const mjModel* m, mjData* d, int instance, int capability) {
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

int tire_init(const mjModel* m, mjData* d, int instance) {
  Tire* t = tire_create(m, instance);
  if (!t) return -1;
  d->plugin_data[instance] = (uintptr_t)t;
  d->plugin_state[m->plugin_stateadr[instance]] = 0.0;
  return 0;
}

void tire_destroy(mjData* d, int instance) {
  free((Tire*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

void tire_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  (void)m;
  (void)plugin_data;
  (void)instance;
  plugin_state[0] = 0.0;
}


