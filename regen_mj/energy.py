"""The self-powered ELEMRD: winding -> diode bridge -> DC-DC converter -> supercapacitor -> coil.

One chain per strut, vectorised over (nsim,) struts, stepped by `regen_mj.elemrd.ElemrdDynamics`
when ``ElemrdParams.energy`` is set (docs/energy.md has the circuit, the parameters and why).
Each physics step of length dt, with the EMF e = ke(x) v held over the step:

1. **Winding and bridge.** L di/dt = e - (R0 + Ra) i - 2 V_d sgn(i), the bridge blocking
   (i = 0) while |e| <= 2 V_d. Solved exactly over the step: one exponential segment toward
   i_t = (e - 2 V_d s) / R on the conducting side s, and, if the current reaches zero inside the
   step, a second segment (the other side, or blocked) from the zero-crossing time
   tau log1p(|i0| / |i_t|). No smoothing is needed: every branch is closed-form. The step's
   charge q1 = integral of i dt and q2 = integral of i^2 dt are closed-form too, and the force
   uses the step-mean current i_mean = q1 / dt, so Fe v = e i_mean: the mechanical power the
   generator takes is exactly the generated energy of the step.
2. **Converter.** Resistor emulation at Ra: its input energy is Ra q2; it delivers
   eta_c Ra q2 to the store (constant efficiency).
3. **Coil from the store.** The driver's current I (the usual driver update, docs/elemrd.md) is
   capped so that what the driver draws, (R_c I^2 dt + L_c (I^2 - I_prev^2) / 2) / eta_d, does not
   take the store below C V_min^2 / 2; the demand is met on a step where the cap does not bind.
   With an empty store the cap brings the coil current down (returning its field energy) and the
   damper runs on its passive parts (C0, the generator, the cogging).
4. **Store.** Energy state W = C V^2 / 2: W += (delivered - drawn) - ESR loss - leakage, the
   ESR loss R_esr I_s^2 dt with I_s the terminal current of the net power at V, the leakage
   V^2 dt / R_leak at the step's start; what would exceed C V_max^2 / 2 goes to a shunt (dumped).

The accounts close by construction: every loss term is a discrete quantity that also updates a
state, and the store and field energies are read from the states (not summed), so
``energy_balance_error`` measures how exactly the closed forms and the state updates agree.
"""

from __future__ import annotations

import math

import numpy as np

from .corner_names import CORNERS
from .params import ElemrdParams, EnergyParams

# Per-step terms summed into the accounts, rows of `EnergyChain.terms` (nsim,) each [J].
TERMS = (
    "generated",  # e q1: the generator's electrical energy (= Fe v dt)
    "copper_loss",  # R0 q2
    "rectifier_loss",  # 2 V_d |q1| per segment
    "converter_input",  # Ra q2
    "converter_loss",  # (1 - eta_c) Ra q2
    "coil",  # R_c I^2 dt, the coil's heat
    "driver_loss",  # drawn - what the coil took (eta_d)
    "esr_loss",  # R_esr I_s^2 dt
    "leakage",  # V^2 dt / R_leak
    "dumped",  # the shunt above V_max
    "demand_met",  # 1 where the store met the coil demand this step, else 0 (not energy)
    "shortfall_start",  # 1 on the first step of a shortfall (not energy)
)
# Per-step signals for logs (rows of `EnergyChain.signals`), in the engines' LOG order.
SIGNALS = (
    "store_voltage",  # V after the step [V]
    "store_current",  # terminal current into the store, charging > 0 [A]
    "rectified_current",  # the bridge's DC output current, step mean |q1| / dt [A]
    "coil_current_demand",  # the driver's coil current without the store's cap [A]
    "coil_demand_met",  # 1 if the store delivered it, else 0 [-]
    "power_load",  # Ra q2 / dt, into the converter [W] (replaces i^2 Ra of the open law)
    "power_copper",  # R0 q2 / dt [W]
    "power_delivered",  # converter output into the store node [W]
)
METRIC_KEYS = (
    "energy_generated", "energy_rectifier_loss", "energy_converter_loss", "energy_copper_loss",
    "energy_coil", "energy_driver_loss", "energy_coil_field_delta", "energy_winding_field_delta",
    "energy_esr_loss", "energy_leakage", "energy_dumped", "energy_store_delta",
    "energy_balance_error", "energy_net", "energy_net_per_km", "self_powered_fraction",
    "coil_shortfall_count", "coil_shortfall_duration", "store_voltage_final", "store_voltage_min",
)


def leak_factor(energy: EnergyParams, dt: float) -> float:
    """2 dt / (C R_leak), the fraction of the store's energy leaked a step [-]; ParameterError
    where it reaches 1 (the explicit update would empty the store, or more, in one step). The
    model builders call it too, before the plugin (which refuses the same) is compiled."""
    e = energy
    factor = 0.0 if math.isinf(e.store_leakage_resistance) else 2.0 * dt / (e.store_capacitance * e.store_leakage_resistance)
    if factor >= 1.0:
        from .errors import ParameterError

        raise ParameterError(
            f"EnergyParams.store_leakage_resistance = {e.store_leakage_resistance!r} ohm: accepted range "
            f"is above 2 dt / C = {2 * dt / e.store_capacitance:g} ohm at dt = {dt} s")
    return factor


class EnergyChain:
    """The loop's states and accounts for ``nsim`` struts at ``dt`` [s].

    States (nsim,): ``winding_current`` i at the end of the step [A], ``store_energy`` W [J].
    `harvest` (step 1-2) returns the step-mean generator current; `supply_coil` (step 3-4) caps
    the coil current and updates the store. Accounts count from step ``account_start`` on
    (the engine sets it to the first metric step), with compensated sums.
    """

    def __init__(self, params: ElemrdParams, nsim: int, dt: float):
        e: EnergyParams = params.energy
        self.params = e
        self.dt = float(dt)
        self.r0, self.ra = params.coil_resistance, params.load_resistance
        self.open = math.isinf(self.ra)
        self.r = self.r0 + self.ra
        self.inductance = params.winding_inductance
        self.tau = 0.0 if self.open else self.inductance / self.r
        self.drop = 2.0 * e.rectifier_forward_voltage  # two diodes conduct
        self.coil_r, self.coil_l = params.excitation_coil_resistance, params.excitation_coil_inductance
        c = e.store_capacitance
        self.capacitance = c
        self.store_floor = 0.5 * c * e.store_voltage_min**2
        self.store_ceiling = 0.5 * c * e.store_voltage_max**2
        self.initial_energy = 0.5 * c * e.store_initial_voltage**2
        # V^2 dt / R_leak = W * (2 dt / (C R_leak)); the explicit update keeps W > 0 below 1.
        self.leak_factor = leak_factor(e, dt)
        self.coil_quadratic = self.coil_r * dt + 0.5 * self.coil_l  # draw = I^2 this - L_c I_prev^2 / 2
        self.nsim = nsim
        self.account_start = 0
        self.terms = np.zeros((len(TERMS), nsim))
        self.signals = np.zeros((len(SIGNALS), nsim))
        self.reset()

    # -- states -------------------------------------------------------------------------------
    def reset(self) -> None:
        n = self.nsim
        self.winding_current = np.zeros(n)
        self.store_energy = np.full(n, self.initial_energy)
        self.store_carry = np.zeros(n)
        self.step_index = 0
        self._met = np.ones(n, dtype=bool)
        self._sums = np.zeros((len(TERMS), n))
        self._carry = np.zeros((len(TERMS), n))  # Kahan compensation
        self._start = None  # (store energy, winding current, coil current) when accounts begin
        self._store_low = np.full(n, np.inf)
        self._coil_end = np.zeros(n)

    def copy_state_from(self, other: EnergyChain) -> None:
        self.winding_current = other.winding_current.copy()
        self.store_energy = other.store_energy.copy()
        self.store_carry = other.store_carry.copy()
        self.step_index = other.step_index
        self._met = other._met.copy()
        self._sums, self._carry = other._sums.copy(), other._carry.copy()
        self._start = None if other._start is None else tuple(a.copy() for a in other._start)
        self._store_low = other._store_low.copy()
        self._coil_end = other._coil_end.copy()

    def restore(self, *, store_energy, store_carry, winding_current, sums, start, store_low, coil_end,
                steps: int, account_start: int) -> None:
        """Take the states and sums another implementation of this loop kept (the native plugin,
        regen_mj/native.py), so that `result` gives its accounts: each (nsim,), ``sums`` (len(TERMS),
        nsim); ``start`` the (store energy, carry, winding current, coil current) before the first
        counted step, ``store_low`` the lowest counted store voltage and ``coil_end`` the coil
        current after the last step, all None if no step was counted; ``steps`` run."""
        self.store_energy, self.store_carry = np.array(store_energy), np.array(store_carry)
        self.winding_current = np.array(winding_current)
        self._sums = np.array(sums, dtype=float).reshape(len(TERMS), self.nsim)
        self._start = None if start is None else tuple(np.array(a) for a in start)
        self._store_low = np.full(self.nsim, np.inf) if store_low is None else np.array(store_low)
        self._coil_end = np.zeros(self.nsim) if coil_end is None else np.array(coil_end)
        self.step_index, self.account_start = int(steps), int(account_start)

    @property
    def store_voltage(self) -> np.ndarray:
        """V = sqrt(2 W / C) [V], (nsim,)."""
        return np.sqrt(2.0 * self.store_energy / self.capacitance)

    # -- step 1-2: winding, bridge, converter --------------------------------------------------
    def _segment(self, i_a, target, s):
        """Exponential from i_a toward ``target`` for time s: (i_b, integral i, integral i^2)."""
        tau = self.tau
        decay = np.exp(-s / tau)
        a1 = -tau * np.expm1(-s / tau)
        a2 = -0.5 * tau * np.expm1(-2.0 * s / tau)
        d = i_a - target
        i_b = target + d * decay
        q1 = target * s + d * a1
        q2 = target * target * s + 2.0 * target * d * a1 + d * d * a2
        return i_b, q1, q2

    def harvest(self, emf: np.ndarray) -> np.ndarray:
        """Step the winding through the bridge at EMF ``emf`` [V] (nsim,); return the step-mean
        generator current [A] (the force's current)."""
        dt, drop, t = self.dt, self.drop, self.terms
        i0 = self.winding_current
        self._winding_before = i0
        if self.open:
            q1 = q2 = np.zeros_like(emf)
            rect = q1
            i1 = q1
        elif self.tau == 0.0:
            mag = np.maximum(np.abs(emf) - drop, 0.0) / self.r
            i1 = np.copysign(mag, emf)
            q1 = i1 * dt
            q2 = i1 * i1 * dt
            rect = drop * np.abs(q1)
        else:
            # Conducting side s1 at the step's start: the current's sign, or, from zero, the EMF's.
            free = np.sign(emf) * (np.abs(emf) > drop)
            s1 = np.sign(i0)
            s1 = np.where(s1 == 0, free, s1)
            target1 = (emf - drop * s1) / self.r
            # Reaches zero inside the step if the target lies on the other side (then target1 != 0).
            crosses = s1 * target1 < 0
            ratio = np.divide(np.abs(i0), np.abs(target1), out=np.full_like(i0, np.inf), where=crosses)
            t0 = self.tau * np.log1p(ratio)
            crosses &= t0 < dt
            span1 = np.where(crosses, t0, dt)
            span1 = np.where(s1 == 0, 0.0, span1)
            target1 = np.where(s1 == 0, 0.0, target1)
            i_mid, q1a, q2a = self._segment(i0, target1, span1)
            if crosses.any():
                i_mid = np.where(crosses, 0.0, i_mid)  # exactly zero at the crossing
                s2 = np.where(crosses, free, 0.0)  # after the crossing: the other side, or blocked
                span2 = np.where(s2 != 0, dt - span1, 0.0)
                target2 = np.where(s2 != 0, (emf - drop * s2) / self.r, 0.0)
                i1, q1b, q2b = self._segment(i_mid, target2, span2)
                i1 = np.where(s2 != 0, i1, i_mid)
                q1 = q1a + q1b
                q2 = q2a + q2b
                rect = drop * (np.abs(q1a) + np.abs(q1b))
            else:  # no second segment anywhere: what the branch above gives then, bit for bit
                i1, q1, q2 = i_mid, q1a, q2a
                rect = drop * np.abs(q1a)
        np.multiply(emf, q1, out=t[0])
        np.multiply(self.r0, q2, out=t[1])
        t[2] = rect
        if self.open:
            t[3] = 0.0
        else:
            np.multiply(self.ra, q2, out=t[3])
        self._delivered = t[3] * self.params.converter_efficiency
        np.subtract(t[3], self._delivered, out=t[4])
        self.winding_current = i1
        mean = q1 / dt
        sig = self.signals
        np.abs(mean, out=sig[2])
        np.divide(t[3], dt, out=sig[5])
        np.divide(t[1], dt, out=sig[6])
        np.divide(self._delivered, dt, out=sig[7])
        return mean

    # -- step 3-4: coil from the store, store update ------------------------------------------
    def supply_coil(self, previous: np.ndarray, demand: np.ndarray) -> np.ndarray:
        """The coil current [A] (nsim,) the store can carry this step, given the driver's
        ``demand`` [A] and the coil current before the step ``previous`` [A]; updates the store."""
        e, dt, t, sig = self.params, self.dt, self.terms, self.signals
        w = self.store_energy
        carry_before = self.store_carry
        leak = w * self.leak_factor
        eta_d = e.driver_efficiency
        half_l = 0.5 * self.coil_l
        field_before = half_l * previous * previous
        # Most the coil may draw: the store above its floor plus this step's delivery, less leakage.
        budget = np.maximum(w - leak - self.store_floor + self._delivered, 0.0)
        cap = np.sqrt((budget * eta_d + field_before) / self.coil_quadratic)
        met = demand <= cap
        current = np.where(met, demand, cap)
        coil_heat = self.coil_r * dt * current * current
        taken = coil_heat + (half_l * current * current - field_before)  # by the coil [J]
        drawn = np.where(taken > 0, taken / eta_d, taken * eta_d)  # from the store [J]
        net = self._delivered - drawn
        # Terminal current of the net power P at V: R_esr I^2 + V I = P (the root near P / V).
        v = np.sqrt(2.0 * w / self.capacitance)
        p = net / dt
        root = np.sqrt(np.maximum(v * v + 4.0 * e.store_esr * p, 0.0))
        i_s = 2.0 * p / (v + root)  # v > 0: the floor keeps W > 0
        esr = e.store_esr * i_s * i_s * dt
        # W += increment, compensated (Kahan): W holds hundreds of joules and a step adds
        # millijoules, so plain additions would lose the accounts' last digits over a run. The
        # store's energy is W - store_carry (Kahan's running error).
        y = ((net - esr) - leak) - self.store_carry
        w_sum = w + y
        carry = (w_sum - w) - y
        full = (w_sum - carry) > self.store_ceiling  # the shunt takes what exceeds C V_max^2 / 2
        stored = np.where(full, self.store_ceiling, w_sum)
        dumped = np.where(full, (w_sum - self.store_ceiling) - carry, 0.0)
        self.store_carry = np.where(full, 0.0, carry)
        t[5] = coil_heat
        np.subtract(drawn, taken, out=t[6])
        t[7] = esr
        t[8] = leak
        t[9] = dumped
        t[10] = met
        t[11] = self._met & ~met
        self._met = met
        self.store_energy = stored
        np.sqrt(2.0 * stored / self.capacitance, out=sig[0])
        sig[1] = i_s
        sig[3] = demand
        sig[4] = met
        self._count((w, carry_before, self._winding_before, previous), current)
        return current

    def _count(self, before: tuple, coil_current: np.ndarray) -> None:
        """Add this step's terms to the accounts if it lies in the counted window; ``before``:
        (store energy, its carry, winding current, coil current) before the step."""
        k = self.step_index
        self.step_index = k + 1
        if k < self.account_start:
            return
        if self._start is None:
            self._start = before
            self.terms[11] = self.terms[10] == 0  # a window that opens short counts one shortfall
        y = self.terms - self._carry
        total = self._sums + y
        self._carry = (total - self._sums) - y
        self._sums = total
        np.minimum(self._store_low, self.signals[0], out=self._store_low)
        self._coil_end = coil_current

    # -- results -------------------------------------------------------------------------------
    def result(self, distance: np.ndarray | float) -> dict[str, np.ndarray]:
        """The accounts over the counted window (`METRIC_KEYS`), each (nsim,); ``distance`` [m]
        travelled in the window gives the net energy per km."""
        s = dict(zip(TERMS, self._sums))
        n = max(self.step_index - self.account_start, 0)
        if self._start is None:
            w0, carry0, i0, c0 = self.store_energy, self.store_carry, self.winding_current, self._coil_end
        else:
            w0, carry0, i0, c0 = self._start
        store_delta = (self.store_energy - w0) - (self.store_carry - carry0)
        winding_delta = 0.5 * self.inductance * (self.winding_current**2 - i0**2)
        coil_delta = 0.5 * self.coil_l * (self._coil_end**2 - c0**2)
        out = {
            "energy_generated": s["generated"],
            "energy_rectifier_loss": s["rectifier_loss"],
            "energy_converter_loss": s["converter_loss"],
            "energy_copper_loss": s["copper_loss"],
            "energy_coil": s["coil"],
            "energy_driver_loss": s["driver_loss"],
            "energy_coil_field_delta": coil_delta,
            "energy_winding_field_delta": winding_delta,
            "energy_esr_loss": s["esr_loss"],
            "energy_leakage": s["leakage"],
            "energy_dumped": s["dumped"],
            "energy_store_delta": store_delta,
        }
        sinks = [out[k] for k in out if k != "energy_generated"]
        residual = out["energy_generated"] - sum(sinks)
        gross = np.abs(out["energy_generated"]) + sum(np.abs(x) for x in sinks)
        with np.errstate(divide="ignore", invalid="ignore"):
            out["energy_balance_error"] = np.where(gross > 0, np.abs(residual) / gross, 0.0)
        out["energy_net"] = store_delta + s["dumped"]
        with np.errstate(divide="ignore", invalid="ignore"):
            out["energy_net_per_km"] = np.where(np.asarray(distance) > 0,
                                                out["energy_net"] / (np.asarray(distance) / 1000.0), 0.0)
        out["self_powered_fraction"] = s["demand_met"] / max(n, 1)
        out["coil_shortfall_count"] = s["shortfall_start"]
        out["coil_shortfall_duration"] = (n - s["demand_met"]) * self.dt
        out["store_voltage_final"] = self.store_voltage
        out["store_voltage_min"] = np.where(np.isfinite(self._store_low), self._store_low, self.store_voltage)
        return {k: np.asarray(v, dtype=float) * np.ones(self.nsim) for k, v in out.items()}


def block_signals(block: np.ndarray) -> dict[str, np.ndarray]:
    """The engine's block of `EnergyChain.signals` rows, (n, len(SIGNALS), nsim), as named
    (n, nsim) signals (views)."""
    return {name: block[:, k] for k, name in enumerate(SIGNALS)}



def extra_signals(names: tuple[str, ...], signals: dict | None = None) -> tuple[str, ...]:
    """The loop's `SIGNALS` not already in ``names`` (and, if ``signals`` is given, present in it)."""
    return tuple(k for k in SIGNALS if k not in names and (signals is None or k in signals))


def vehicle_accounts(chain: EnergyChain, ncorner: int, nsim: int, distance: float) -> dict[str, np.ndarray]:
    """The accounts of a run (`EnergyChain.result`, ``distance`` [m] of the metric window): as
    they are for one corner, per corner and for the car for the full car (`corner_metrics`)."""
    accounts = chain.result(distance)
    if ncorner == 1:
        return accounts
    return corner_metrics(accounts, nsim, CORNERS)


def corner_metrics(per_strut: dict[str, np.ndarray], nsim: int, corners: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The full car's accounts from its (ncorner nsim,) corner-major strut results:
    ``<key>_<corner>`` for every key, and the car's: energies and shortfall durations summed over
    the corners, the balance error the worst corner's, the self-powered fraction and the store
    voltages the lowest corner's (one chain per corner, no shared store)."""
    out: dict[str, np.ndarray] = {}
    for key, value in per_strut.items():
        per = value.reshape(len(corners), nsim)
        for c, corner in enumerate(corners):
            out[f"{key}_{corner}"] = per[c].copy()
        if key in ("energy_balance_error",):
            out[key] = per.max(axis=0)
        elif key in ("self_powered_fraction", "store_voltage_final", "store_voltage_min"):
            out[key] = per.min(axis=0)
        else:
            out[key] = per.sum(axis=0)
    return out
