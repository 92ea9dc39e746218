// Registration of the two plugins with MuJoCo, the mujoco version this library was built against,
// and the state layout exported to Python (regen_mj.plugin.layout(): no offset typed twice).

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "elemrd.h"
#include "tire.h"

#ifndef REGEN_MJ_MUJOCO_VERSION
#define REGEN_MJ_MUJOCO_VERSION "unknown"
#endif

// The mujoco version this library was compiled against (read by regen_mj before loading).
const char* regen_mj_plugin_mujoco_version(void) { return REGEN_MJ_MUJOCO_VERSION; }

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
