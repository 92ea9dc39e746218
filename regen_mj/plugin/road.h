// The road both plugins read: a profile stored in the model (a numeric field), at x = u t.
#ifndef REGEN_MJ_ROAD_H
#define REGEN_MJ_ROAD_H

#include <math.h>
#include <stddef.h>

#include <mujoco/mujoco.h>

// The road profile of the model: numeric field data = [start, spacing, nx, nroads, heights...]
// with heights road-major (nroads x nx); road r of simulation is chosen by the tire's plugin state.
typedef struct {
  int nx, nroads;
  double start, spacing, speed, timestep, offset;  // offset: how far ahead of x = u t it reads [m]
  const double* heights;  // into m->numeric_data (the model outlives every mjData)
} Road;

// Parse and check the road of plugin `instance` (config road, speed, offset); 0 or -1 with a warning.
int road_parse(const mjModel* m, int instance, Road* road);

// Road height under the patch at step k = round(t / dt), x = u k dt (+ offset): the expression of
// regen_mj/rollout.py road_heights (u * k * dt, then linear interpolation on the grid), one for one.
static inline double road_height_at(const Road* road, double k, double road_index) {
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

static inline double road_height(const Road* road, const mjData* d, double road_index) {
  return road_height_at(road, nearbyint(d->time / road->timestep), road_index);
}


#endif
