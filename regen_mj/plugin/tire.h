// The tire plugin's callbacks (tire.c; register.c registers them).
#ifndef REGEN_MJ_TIRE_H
#define REGEN_MJ_TIRE_H

#include <mujoco/mujoco.h>

int tire_nstate(const mjModel* m, int instance);
int tire_init(const mjModel* m, mjData* d, int instance);
void tire_destroy(mjData* d, int instance);
void tire_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance);
void tire_compute(const mjModel* m, mjData* d, int instance, int capability);

#endif
