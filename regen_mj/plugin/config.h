// Reading and checking the plugins' config (every numeric key against config_bounds.h), and the
// numpy operations the laws mirror (np.interp, np.maximum, np.minimum).
#ifndef REGEN_MJ_CONFIG_H
#define REGEN_MJ_CONFIG_H

#include <math.h>

#include <mujoco/mujoco.h>

typedef struct {
  int n;
  double* x;
  double* y;
} Table;

// np.interp(x, xp, fp) for one x, strictly increasing xp (numpy/core/src/multiarray/compiled_base.c).
static inline double interp(double x, const Table* t) {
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

// The value of config `key` of plugin `instance`, NULL where absent or "" (MuJoCo gives "" for both).
const char* config(const mjModel* m, int instance, const char* key);
// A number in the key's bound (config_bounds.toml); 0 on success, -1 with a warning naming the key.
int read_number(const mjModel* m, int instance, const char* key, double fallback, int required,
                int allow_inf, double* out);
// A whitespace-separated list of numbers, each in the key's bound; its length (>= 0) or -1.
int read_list(const mjModel* m, int instance, const char* key, double** out);
int strictly_increasing(const double* x, int n);

#endif
