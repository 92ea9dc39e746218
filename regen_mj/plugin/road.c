// The road profile of the model, parsed and checked once at init.

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "config.h"
#include "road.h"

int road_parse(const mjModel* m, int instance, Road* road) {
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
  // The counts checked as doubles before any cast, and nx nroads in double arithmetic: an int
  // product wrapped (65537 x 65536), the header passed, and the tire read outside the numeric.
  int counts = data[2] >= 2 && data[2] <= INT32_MAX && data[2] == floor(data[2]) &&
               data[3] >= 1 && data[3] <= INT32_MAX && data[3] == floor(data[3]);
  road->nx = counts ? (int)data[2] : 0;
  road->nroads = counts ? (int)data[3] : 0;
  if (!counts || !(road->spacing >= DBL_MIN && isfinite(road->spacing)) ||
      (double)size != 4.0 + (double)road->nx * (double)road->nroads) {
    mju_warning("regen_mj.tire: numeric '%s': header [start, spacing, nx, nroads] = [%g, %g, %g, %g] does "
                "not match its %d values", name, data[0], data[1], data[2], data[3], size);
    return -1;
  }
  road->heights = data + 4;
  if (!isfinite(road->start)) {
    mju_warning("regen_mj.tire: numeric '%s': start = %g must be finite", name, road->start);
    return -1;
  }
  for (size_t i = 0; i < (size_t)road->nx * (size_t)road->nroads; i++) {
    if (!isfinite(road->heights[i])) {
      mju_warning("regen_mj.tire: numeric '%s': height %zu = %g must be finite", name, i, road->heights[i]);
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

