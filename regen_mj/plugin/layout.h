// The ELEMRD plugin's state layout (per actuator), the self-powered loop's block and the laws:
// one definition, exported to Python as a table (register.c kLayout, regen_mj.plugin.layout()).
#ifndef REGEN_MJ_LAYOUT_H
#define REGEN_MJ_LAYOUT_H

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
extern const char* const kLawNames[];  // the config "law" of each Law (laws.c)
#define NLAW 8

#endif
