"""Independent Python reference plant: the yardstick the plant FMU is validated against.

Written from the paper's equations (Tar, Rudas, Bito, Kosuge, eqs. 6-13) as
docs/reading-the-paper.md reads them, not from the FMU's C code, and integrated by ``scipy.integrate.solve_ivp`` at tight
tolerances. It takes the same parameters by the same names as the FMU, with defaults from the one
table ``plant.toml`` (through :func:`hydrocyl.models.parameters.default_parameters`).

SI units throughout: m, m/s, Pa, N, kg, s. States (y, v, p_A, p_B, z); inputs U (valve signal,
1) and F_d (disturbance force, N), held constant between communication points (zero-order hold).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from hydrocyl.models.parameters import (FRICTION_MODELS, PLANT, check_parameters,
                                       default_parameters, output_names, parameter_value,
                                       state_scales)

# The reference's own integration tolerances (not the FMU's rtol/atol parameters, which it
# ignores). Measured against runs at rtol 1e-13, Radau at rtol 1e-9 stays within about 1e-10 of
# each output's scale on valve steps, with E_oil = 1.8e7 and 1.8e9 Pa alike: three or more
# orders below the validation tolerances, so a validation failure is the FMU's, not the
# reference's. The absolute tolerance is relative to each state's nominal scale (state_scales).
REFERENCE_RTOL = 1e-9
REFERENCE_ATOL = 1e-11
# Radau (implicit, order 5, L-stable): the pressure dynamics are stiff (eigenvalues up to
# E_oil A_A^2 / (m V), and unbounded near p_A -> p_0 where the square root of eq. 10 has infinite
# slope; the end-stop contact adds k_stop / m = 2e6 1/s^2), so an explicit method would need
# steps far below the accuracy demand. Of scipy's implicit methods it is the accurate one at a
# given rtol (BDF and LSODA land about 100 rtol off the rtol 1e-13 run, Radau below rtol), and
# it restarts cleanly at every communication point.
REFERENCE_METHOD = "Radau"


# Width (Pa) of the band around the zero of eq. 10's square roots within which the reference
# rounds the root off smoothly: x / (x^2 + delta^2)^(1/4) instead of sgn(x) sqrt|x|. Why: at a
# stalled piston with the valve open (p_A -> p_0, p_B -> p_r) the exact root is the state's
# equilibrium and has infinite slope there; every Newton iteration of an implicit solver then
# flips the sign of its iterate (x -> -x for sqrt) and the step size collapses to 1e-11 s.
# The rounded root is the exact one to a relative 1e-16 once |x| > 1e4 delta, and moves any
# pressure by less than delta: 1e-6 Pa is 5e-14 of p_0, far below the reference's tolerance.
ROOT_ROUNDING_PA = 1e-6


def _flow_root(x: float, dp_reg: float) -> float:
    """sgn(x) sqrt|x| of eq. 10 (Pa^0.5) of the pressure difference x (Pa).

    dp_reg = 0 (the paper's law): rounded off within ROOT_ROUNDING_PA of x = 0. dp_reg > 0 (the
    plant's regularisation, plant.toml): inside |x| < dp_reg the odd cubic
    sqrt(dp_reg) (5 s - s^3) / 4 of s = x / dp_reg, which has the root's value and slope at
    |x| = dp_reg; the exact root outside.
    """
    if abs(x) < dp_reg:
        s = x / dp_reg
        return math.sqrt(dp_reg) * (5.0 - s * s) * s / 4.0
    if dp_reg > 0.0:
        return math.copysign(math.sqrt(abs(x)), x)
    return x / math.sqrt(math.sqrt(x * x + ROOT_ROUNDING_PA ** 2))


def _flow_root_slope(x: float, dp_reg: float) -> float:
    """d/dx of _flow_root (Pa^-0.5): 1 / (2 sqrt|x|) away from 0; at 0 1/sqrt(delta) (dp_reg = 0)
    or 1.25 / sqrt(dp_reg)."""
    if abs(x) < dp_reg:
        s = x / dp_reg
        return (5.0 - 3.0 * s * s) / (4.0 * math.sqrt(dp_reg))
    if dp_reg > 0.0:
        return 0.5 / math.sqrt(abs(x))
    r2 = x * x + ROOT_ROUNDING_PA ** 2
    return (0.5 * x * x + ROOT_ROUNDING_PA ** 2) / (r2 * math.sqrt(math.sqrt(r2)))


def _sign(x: float) -> float:
    """sgn(x) with the convention sgn(0) = 0."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


# the values of the Enumeration friction_model (plant.toml's items): LuGre eqs. 12-13, static
# Stribeck curve, Karnopp stick
_FRICTION_VALUES = {name: value for value, name in FRICTION_MODELS.items()}
LUGRE, STRIBECK, KARNOPP = (_FRICTION_VALUES[name] for name in ("LuGre", "Stribeck", "Karnopp"))
# Karnopp's mode while the piston sticks, in place of the slip direction +-1.
STUCK = 0.0


def _held(name: str, value):
    """A parameter's value as the plant holds it: a discrete one's (an Enumeration's item value,
    from its name or value), a Real's as a float."""
    held = parameter_value(name, value)
    return held if PLANT.parameter(name).discrete else float(held)


class ReferencePlant:
    """The hydraulic cylinder with the chosen friction model and end stops (eqs. 6-13).

    friction_model 0 is LuGre (eqs. 12-13); 1 the static Stribeck curve
    F_f = g(v) tanh(v / v_reg) + F_v v; 2 Karnopp's stick model: inside |v| < dv_stick with the
    net driving force within F_C + F_S the piston sticks (v = a = 0, friction = the net force),
    else F_f = g(v) sgn(v) + F_v v. The stick and breakaway instants and the zero crossings of
    v are located as solve_ivp events and the integration restarts there, so no discontinuity
    falls inside a step.

    ``parameters`` overrides the defaults of ``plant.toml`` by FMI name (an Enumeration by item
    name or value); unknown names and values that violate the table's checks raise ValueError. The FMU's solver parameters ``rtol`` and
    ``atol`` and its ``solver`` are accepted (same names) but do not affect the reference, whose own tolerances are
    the arguments of :meth:`simulate`.
    """

    def __init__(self, parameters: Mapping[str, float] | None = None):
        overrides = {name: _held(name, value) for name, value in (parameters or {}).items()}
        check_parameters(overrides)
        self.parameters = default_parameters() | overrides
        p = self.parameters
        self._m, self._A_A, self._phi, self._H = p["m"], p["A_A"], p["phi"], p["H"]
        self._A_B = p["A_A"] / p["phi"]
        self._V_pipeA, self._V_pipeB, self._E_oil = p["V_pipeA"], p["V_pipeB"], p["E_oil"]
        self._valve_gain = p["B_v"] * p["K_v"]
        self._p_0, self._p_r, self._U_max = p["p_0"], p["p_r"], p["U_max"]
        self._sigma_0, self._sigma_1 = p["sigma_0"], p["sigma_1"]
        self._F_C, self._F_S, self._F_v, self._v_s = p["F_C"], p["F_S"], p["F_v"], p["v_s"]
        self._k_stop, self._d_stop = p["k_stop"], p["d_stop"]
        self._friction = int(p["friction_model"])
        self._v_reg, self._dv_stick = p["v_reg"], p["dv_stick"]
        self._dp_reg = p["dp_reg"]
        self._F_breakaway = p["F_C"] + p["F_S"]

    def initial_state(self) -> np.ndarray:
        """(y, v, p_A, p_B, z) at t = 0 from the *_start parameters (m, m/s, Pa, Pa, m)."""
        p = self.parameters
        return np.array([p["y_start"], p["v_start"], p["p_A_start"], p["p_B_start"],
                         p["z_start"]])

    def state_scales(self) -> np.ndarray:
        """Nominal magnitude of each state in the order (y, v, p_A, p_B, z), as ``plant.toml``'s
        ``[state]`` table defines it (:func:`hydrocyl.models.parameters.state_scales`)."""
        return np.array(list(state_scales(self.parameters).values()))

    def branch_offsets(self, U: float) -> tuple[float, float]:
        """The pressures (Pa) at which eq. 10's square roots vanish on U's branch: (p_0, p_r)
        for chambers (A, B) when U >= 0, (p_r, p_0) when U < 0.

        The integration carries each pressure as its difference from this point: near it the
        flow is sgn(d) sqrt|d| of a difference d that absolute pressures of 2e7 Pa resolve
        only to 4e-9 Pa, while the equilibrium at a stalled piston sits there within a few
        of those steps (d ~ (A_A v / (B_v K_v U))^2), and the solver would chase rounding.
        """
        return (self._p_0, self._p_r) if U >= 0.0 else (self._p_r, self._p_0)

    def _end_stop(self, y, v):
        """(F_stop in N, contact active): a spring-damper contact that only pushes."""
        if y < 0.0:
            push = -self._k_stop * y - self._d_stop * v
            if push > 0.0:
                return push, True
        elif y > self._H:
            push = -self._k_stop * (y - self._H) - self._d_stop * v
            if push < 0.0:
                return push, True
        return 0.0, False

    def _driving_force(self, y, v, s_A, s_B, F_d, c_A, c_B):
        """Every force on the piston but friction (eq. 6), N."""
        pressure_difference = (c_A - c_B / self._phi) + (s_A - s_B / self._phi)
        return pressure_difference * self._A_A - F_d + self._end_stop(y, v)[0]

    def karnopp_mode(self, y, v, s_A, s_B, F_d, c_A, c_B):
        """Karnopp's mode from the state alone: STUCK at v = 0 with the net force within
        F_C + F_S, else the slip direction sgn(v), at v = 0 that of the net force."""
        F_drive = self._driving_force(y, v, s_A, s_B, F_d, c_A, c_B)
        if v == 0.0 and abs(F_drive) <= self._F_breakaway:
            return STUCK
        return _sign(v) if v != 0.0 else _sign(F_drive)

    def stick_indicator(self, y, v, s_A, s_B, F_d, c_A, c_B):
        """Negative where the slipping piston must stick: |v| < dv_stick and the net force
        within F_C + F_S (the FMU's event indicator, the same function)."""
        F_drive = self._driving_force(y, v, s_A, s_B, F_d, c_A, c_B)
        return max(abs(v) / self._dv_stick - 1.0, abs(F_drive) / self._F_breakaway - 1.0)

    def _evaluate(self, y, v, s_A, s_B, z, U, F_d, c_A, c_B, want_jerk, mode=None):
        """State derivatives, friction force and (optionally) the jerk at one instant.

        The pressures are p_A = c_A + s_A, p_B = c_B + s_B (Pa), so that the square-root
        arguments are formed from the small differences s_A, s_B (see branch_offsets); with
        c_A = c_B = 0 they are the absolute pressures. ``mode`` is Karnopp's (STUCK or the slip
        direction, held over an integration segment; None: from the state). Returns (dy, dv,
        dp_A, dp_B, dz, F_f, jerk); jerk is None unless want_jerk.
        """
        U_eff = min(max(U, -self._U_max), self._U_max)
        V_A = self._V_pipeA + self._A_A * y                       # eq. 9
        V_B = self._V_pipeB + self._A_B * (self._H - y)
        if U_eff >= 0.0:                                          # eq. 10
            a1 = _flow_root((self._p_0 - c_A) - s_A, self._dp_reg)
            a2 = _flow_root((c_B - self._p_r) + s_B, self._dp_reg)
        else:
            a1 = _flow_root((c_A - self._p_r) + s_A, self._dp_reg)
            a2 = _flow_root((self._p_0 - c_B) - s_B, self._dp_reg)
        dp_A = self._E_oil / V_A * (-self._A_A * v + self._valve_gain * a1 * U_eff)  # eq. 7
        dp_B = self._E_oil / V_B * (self._A_B * v - self._valve_gain * a2 * U_eff)   # eq. 8

        speed = abs(v)
        stribeck = self._F_S * math.exp(-speed / self._v_s)
        g = self._F_C + stribeck                                  # eq. 12
        F_stop, contact_active = self._end_stop(y, v)
        pressure_difference = (c_A - c_B / self._phi) + (s_A - s_B / self._phi)
        dz = 0.0
        if self._friction == LUGRE:
            dz = v - self._sigma_0 * speed * z / g
            F_f = self._sigma_0 * z + self._sigma_1 * dz + self._F_v * v  # eq. 13
        elif self._friction == STRIBECK:
            F_f = g * math.tanh(v / self._v_reg) + self._F_v * v
        else:
            if mode is None:
                mode = self.karnopp_mode(y, v, s_A, s_B, F_d, c_A, c_B)
            if mode == STUCK:   # friction holds the net force: v and a stay 0
                F_f = pressure_difference * self._A_A - F_d + F_stop
                return 0.0, 0.0, dp_A, dp_B, 0.0, F_f, (0.0 if want_jerk else None)
            F_f = g * mode + self._F_v * v

        a = (pressure_difference * self._A_A - F_f - F_d + F_stop) / self._m  # eq. 6

        jerk = None
        if want_jerk:
            # d/dt of eq. 6 with U and F_d held: chain rule through the states' derivatives.
            if self._friction == LUGRE:
                sgn_v = _sign(v)
                dg = -(stribeck / self._v_s) * sgn_v * a
                ddz = a - self._sigma_0 * (sgn_v * a * z / g + speed * dz / g
                                           - speed * z * dg / (g * g))
                dF_f = self._sigma_0 * dz + self._sigma_1 * ddz + self._F_v * a
            elif self._friction == STRIBECK:
                ratio = math.tanh(v / self._v_reg)
                dg = -(stribeck / self._v_s) * _sign(v) * a
                dF_f = dg * ratio + g * (1.0 - ratio * ratio) * a / self._v_reg + self._F_v * a
            else:   # d/dt (g(v) d + F_v v), d|v|/dt = d a with d the slip direction
                dF_f = -(stribeck / self._v_s) * a + self._F_v * a
            dF_stop = -self._k_stop * v - self._d_stop * a if contact_active else 0.0
            jerk = ((dp_A - dp_B / self._phi) * self._A_A - dF_f + dF_stop) / self._m
        return v, a, dp_A, dp_B, dz, F_f, jerk

    def _jacobian(self, y, v, s_A, s_B, z, U, F_d, c_A, c_B, mode=None):
        """d(derivatives)/d(y, v, p_A, p_B, z), 5 x 5, analytic, inputs held (see jacobian);
        ``mode`` as in _evaluate."""
        U_eff = min(max(U, -self._U_max), self._U_max)
        E, A_A, A_B = self._E_oil, self._A_A, self._A_B
        V_A = self._V_pipeA + A_A * y
        V_B = self._V_pipeB + A_B * (self._H - y)
        _, _, dp_A, dp_B, _, _, _ = self._evaluate(y, v, s_A, s_B, z, U, F_d, c_A, c_B,
                                                   want_jerk=False, mode=mode)
        if U_eff >= 0.0:
            da1_dp_A = -_flow_root_slope((self._p_0 - c_A) - s_A, self._dp_reg)
            da2_dp_B = _flow_root_slope((c_B - self._p_r) + s_B, self._dp_reg)
        else:
            da1_dp_A = _flow_root_slope((c_A - self._p_r) + s_A, self._dp_reg)
            da2_dp_B = -_flow_root_slope((self._p_0 - c_B) - s_B, self._dp_reg)

        speed, sgn_v = abs(v), _sign(v)
        stribeck = self._F_S * math.exp(-speed / self._v_s)
        g = self._F_C + stribeck
        dg_dv = -(stribeck / self._v_s) * sgn_v
        ddz_dv = 1.0 - self._sigma_0 * z * (sgn_v / g - speed * dg_dv / (g * g))
        ddz_dz = -self._sigma_0 * speed / g
        dF_f_dv = self._sigma_1 * ddz_dv + self._F_v
        dF_f_dz = self._sigma_0 + self._sigma_1 * ddz_dz
        if self._friction != LUGRE:   # static curves: no bristle state
            ddz_dv = ddz_dz = dF_f_dz = 0.0
            if self._friction == STRIBECK:
                ratio = math.tanh(v / self._v_reg)
                dF_f_dv = (dg_dv * ratio + g * (1.0 - ratio * ratio) / self._v_reg
                           + self._F_v)
            else:
                if mode is None:
                    mode = self.karnopp_mode(y, v, s_A, s_B, F_d, c_A, c_B)
                dF_f_dv = -(stribeck / self._v_s) + self._F_v   # g'(v) sgn(v) = -F_S e/v_s

        dF_stop_dy = dF_stop_dv = 0.0
        if y < 0.0 and -self._k_stop * y - self._d_stop * v > 0.0:
            dF_stop_dy, dF_stop_dv = -self._k_stop, -self._d_stop
        elif y > self._H and -self._k_stop * (y - self._H) - self._d_stop * v < 0.0:
            dF_stop_dy, dF_stop_dv = -self._k_stop, -self._d_stop

        m = self._m
        jacobian = np.array([
            [0.0, 1.0, 0.0, 0.0, 0.0],
            [dF_stop_dy / m, (dF_stop_dv - dF_f_dv) / m, A_A / m, -A_A / (self._phi * m),
             -dF_f_dz / m],
            [-A_A / V_A * dp_A, -E * A_A / V_A, E / V_A * self._valve_gain * U_eff * da1_dp_A,
             0.0, 0.0],
            [A_B / V_B * dp_B, E * A_B / V_B, 0.0,
             -E / V_B * self._valve_gain * U_eff * da2_dp_B, 0.0],
            [0.0, ddz_dv, 0.0, 0.0, ddz_dz],
        ])
        if self._friction == KARNOPP and mode == STUCK:
            jacobian[:2] = 0.0   # y and v held
        return jacobian

    def jacobian(self, state: Sequence[float], U: float, F_d: float) -> np.ndarray:
        """d(derivatives)/d(state), 5 x 5, analytic, with the inputs held.

        The implicit solver needs it near p_A -> p_0 (or p_B -> p_r, and the tank side on the
        U < 0 branch): there the square root of eq. 10 has unbounded slope within a fraction
        of a pascal of the state, so a finite-difference Jacobian (perturbations of ~0.3 Pa
        on 2e7 Pa) straddles the singular point and Newton fails, step after step.
        """
        y, v, p_A, p_B, z = (float(x) for x in state)
        return self._jacobian(y, v, p_A, p_B, z, float(U), float(F_d), 0.0, 0.0)

    def derivatives(self, state: Sequence[float], U: float, F_d: float) -> np.ndarray:
        """d(y, v, p_A, p_B, z)/dt (eqs. 6-8, 12) at ``state`` with inputs U (1), F_d (N)."""
        y, v, p_A, p_B, z = (float(x) for x in state)
        rates = self._evaluate(y, v, p_A, p_B, z, float(U), float(F_d), 0.0, 0.0,
                               want_jerk=False)
        return np.array(rates[:5])

    def outputs(self, state: Sequence[float], U: float, F_d: float) -> dict[str, float]:
        """The FMU's outputs y, v, a, jerk, p_A, p_B, F_f, z at ``state`` with inputs held."""
        y, v, p_A, p_B, z = (float(x) for x in state)
        c_A, c_B = self.branch_offsets(float(U))
        return self._outputs(y, v, p_A - c_A, p_B - c_B, z, float(U), float(F_d), c_A, c_B)

    def _outputs(self, y, v, s_A, s_B, z, U, F_d, c_A, c_B):
        _, a, _, _, _, F_f, jerk = self._evaluate(y, v, s_A, s_B, z, U, F_d, c_A, c_B,
                                                  want_jerk=True)
        return {"y": y, "v": v, "a": a, "jerk": jerk, "p_A": c_A + s_A, "p_B": c_B + s_B,
                "F_f": F_f, "z": z}

    def simulate(self, step_size: float, U: Sequence[float], F_d: Sequence[float],
                 rtol: float = REFERENCE_RTOL, atol: float = REFERENCE_ATOL,
                 method: str = REFERENCE_METHOD) -> dict[str, np.ndarray]:
        """Run from t = 0 with U[k], F_d[k] held on [k h, (k+1) h), h = ``step_size`` (s).

        Returns ``"time"`` (N + 1 points) and every output at those points: at t_0 with the
        inputs U[0], F_d[0]; at t_(k+1) with the inputs of the interval that ends there,
        U[k], F_d[k] (what an FMU reports after its doStep). The integration restarts at every
        communication point, so the discontinuous inputs and the branch switch of eq. 10
        never fall inside a step. ``atol`` is relative to :meth:`state_scales`.
        """
        U = np.asarray(U, dtype=float)
        F_d = np.asarray(F_d, dtype=float)
        if U.shape != F_d.shape or U.ndim != 1 or len(U) == 0:
            raise ValueError("U and F_d must be equally long, non-empty 1-D sequences")
        if not step_size > 0:
            raise ValueError(f"step_size = {step_size} s must be positive")
        absolute_tolerance = atol * self.state_scales()
        names = output_names()
        results = {name: np.empty(len(U) + 1) for name in names}
        state = self.initial_state()

        def record(index, values):
            for name in names:
                results[name][index] = values[name]

        # Carried as (y, v, p_A - c_A, p_B - c_B, z) with the offsets of the current branch.
        offsets = self.branch_offsets(float(U[0]))
        state[2] -= offsets[0]
        state[3] -= offsets[1]
        record(0, self._outputs(*state.tolist(), float(U[0]), float(F_d[0]), *offsets))
        for k in range(len(U)):
            U_k, F_d_k = float(U[k]), float(F_d[k])
            new_offsets = self.branch_offsets(U_k)
            if new_offsets != offsets:
                state[2] += offsets[0] - new_offsets[0]
                state[3] += offsets[1] - new_offsets[1]
                offsets = new_offsets
            c_A, c_B = offsets
            try:
                state = self._interval(state, k * step_size, (k + 1) * step_size, U_k, F_d_k,
                                       c_A, c_B, method=method, rtol=rtol,
                                       atol=absolute_tolerance)
            except RuntimeError as error:
                raise RuntimeError(f"reference plant: integration failed on interval {k} "
                                   f"(t = {k * step_size} s): {error}") from None
            record(k + 1, self._outputs(*state.tolist(), U_k, F_d_k, c_A, c_B))
        results["time"] = step_size * np.arange(len(U) + 1)
        return results

    def _interval(self, state, t_start, t_end, U, F_d, c_A, c_B, **solver):
        """The state at t_end from ``state`` at t_start with the inputs held (``solver``:
        solve_ivp's method, rtol, atol). Karnopp's model is integrated segment by segment
        between its events: stick (the stick indicator falls below 0: v = 0 from there),
        breakaway (the net force exceeds F_C + F_S) and reversal (v crosses 0)."""
        def solve(t, x, mode, events):
            solution = solve_ivp(
                lambda _, x: self._evaluate(*x.tolist(), U, F_d, c_A, c_B, False, mode)[:5],
                (t, t_end), x, jac=lambda _, x: self._jacobian(*x.tolist(), U, F_d, c_A, c_B,
                                                                mode),
                events=events, **solver)
            if not solution.success:
                raise RuntimeError(solution.message)
            return solution

        if self._friction != KARNOPP:
            return solve(t_start, state, None, None).y[:, -1]

        def net_force(x):
            return self._driving_force(x[0], x[1], x[2], x[3], F_d, c_A, c_B)

        def stick(_, x):
            return self.stick_indicator(x[0], x[1], x[2], x[3], F_d, c_A, c_B)

        def breakaway(_, x):
            return abs(net_force(x)) / self._F_breakaway - 1.0

        stick.terminal = breakaway.terminal = True
        stick.direction, breakaway.direction = -1.0, 1.0
        x, t = np.array(state, dtype=float), t_start
        if stick(t, x) < 0.0:   # an input set at t_start brought the state into the band
            x[1] = 0.0
        mode = self.karnopp_mode(x[0], x[1], x[2], x[3], F_d, c_A, c_B)
        while t < t_end:
            if mode == STUCK:
                events = [breakaway]
            else:
                def reversal(_, x, direction=mode):
                    return direction * x[1]
                reversal.terminal, reversal.direction = True, -1.0
                events = [stick, reversal]
            solution = solve(t, x, mode, events)
            held = x[:2].copy()
            t, x = solution.t[-1], solution.y[:, -1].copy()
            if mode == STUCK:
                x[:2] = held   # y and v held exactly (Radau leaves rounding of 1e-28 m/s)
            if solution.status == 0:
                break
            if mode != STUCK:
                x[1] = 0.0   # stuck, or reversing through v = 0
            stays = len(solution.t_events[0]) > 0 or abs(net_force(x)) <= self._F_breakaway
            mode = STUCK if mode != STUCK and stays else _sign(net_force(x))
        return x
