/* The adaptive controller, one control step per co-simulation step (model_interface.h): a C port
 * of hydrocyl.control.controller.Controller.step for the modes none, fixed and varying, with the
 * rough model of hydrocyl.control.rough_model and the sensor noise of hydrocyl.control.noise.
 * Each expression is written in the order of operations of the Python reference, so that both
 * give the same doubles; the one function that differs is Gamma of eq. 17's weights (libm's
 * tgamma here, CPython's own approximation there; docs/controller-fmu.md). SI units.
 *
 * At a step from t_k (k = the steps done, so t_k = k delta whatever time the importer counts),
 * the inputs are the measurements and the nominal trajectory at t_k; the outputs read after the
 * step are the signals it computed, U the valve signal to apply over [t_k, t_k+1]. */
#include <math.h>
#include <stdint.h>

#include "model_interface.h"

/* x ** 2 as Python computes it: libm's pow, which the compiler would otherwise turn into x * x
   (not always the same double) */
static volatile double two = 2.0;
static double square(double x) { return pow(x, two); }

/* ---- the sensor noise (hydrocyl.control.noise): SplitMix64's output function, counter-based,
   and Box-Muller; channels y 0, v 1, a 2, p_A 3, p_B 4 ---------------------------------------- */

#define GOLDEN 0x9E3779B97F4A7C15ULL

static uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static double uniform(uint64_t key, uint64_t i) {
    return (double)(mix64(key + (i + 1) * GOLDEN) >> 11) * 0x1p-53;
}

/* std times the standard normal of step k on a channel, 0 for std 0 */
static double noise(const ModelVariables *v, int channel, double std, uint64_t k) {
    uint64_t key;
    if (std == 0.0) return 0.0;
    key = mix64((uint64_t)v->noise_seed + (uint64_t)(channel + 1) * GOLDEN);
    return std * (sqrt(-2.0 * log(1.0 - uniform(key, 2 * k)))
                  * cos(6.283185307179586 * uniform(key, 2 * k + 1)));
}

/* ---- the rough model (eq. 16 with eqs. 7-10) ------------------------------------------------ */

static double signed_root(double x) { return x >= 0.0 ? sqrt(x) : -sqrt(-x); }

/* The jerk the rough model expects from U (saturated first), RoughModel.jerk_of. */
static double jerk_of(const ModelVariables *p, double U, double y, double v, double p_A,
                      double p_B) {
    const double V_A = p->V_pipeA + p->A_A * y, V_B = p->V_pipeB + p->A_A / p->phi * (p->H - y);
    double a1, a2, q, dp_A, dp_B;
    U = fmax(-p->U_max, fmin(p->U_max, U));
    a1 = U >= 0.0 ? signed_root(p->p_0 - p_A) : signed_root(p_A - p->p_r);
    a2 = U >= 0.0 ? signed_root(p_B - p->p_r) : signed_root(p->p_0 - p_B);
    q = p->B_v * p->K_v * U;
    dp_A = p->E_oil / V_A * (-p->A_A * v + q * a1);
    dp_B = p->E_oil / V_B * (p->A_A / p->phi * v - q * a2);
    return p->A_A / p->m * (dp_A - dp_B / p->phi);
}

/* U for the commanded jerk, saturated, and the jerk the rough model expects from it
   (RoughModel.valve_signal_and_jerk). */
static double valve_signal(const ModelVariables *p, double jerk, double y, double v, double p_A,
                           double p_B, double *delivered) {
    const double A_A = p->A_A, phi = p->phi, E = p->E_oil;
    const double V_A = p->V_pipeA + A_A * y, V_B = p->V_pipeB + A_A / phi * (p->H - y);
    const double need = p->m * jerk / A_A + E * A_A * v * (1.0 / V_A + 1.0 / (square(phi) * V_B));
    const double scale = E * (p->B_v * p->K_v);
    double gain_positive, gain_negative, U_positive, U_negative, U = 0.0;
    int positive_ok, negative_ok;
    if (need - need != 0.0) return *delivered = NAN;
    gain_positive = scale * (signed_root(p->p_0 - p_A) / V_A + signed_root(p_B - p->p_r) / (phi * V_B));
    gain_negative = scale * (signed_root(p_A - p->p_r) / V_A + signed_root(p->p_0 - p_B) / (phi * V_B));
    U_positive = gain_positive != 0.0 ? need / gain_positive : NAN;
    U_negative = gain_negative != 0.0 ? need / gain_negative : NAN;
    positive_ok = U_positive >= 0.0;
    negative_ok = U_negative < 0.0;
    if (positive_ok && negative_ok) U = U_positive <= -U_negative ? U_positive : U_negative;
    else if (positive_ok) U = U_positive;
    else if (negative_ok) U = U_negative;
    else if (!(gain_positive == gain_positive && gain_negative == gain_negative))
        return *delivered = NAN;  /* a NaN chamber pressure */
    if (positive_ok || negative_ok) {
        if (-p->U_max <= U && U <= p->U_max) {
            *delivered = jerk;
            return U;
        }
        U = U > 0.0 ? p->U_max : -p->U_max;
    }
    *delivered = jerk_of(p, U, y, v, p_A, p_B);
    return U;
}

/* ---- the deformation for n = 1 (hydrocyl.control.symplectic's *_1d) ------------------------- */


static double deformed_input(double desired, double observed, double previous, double dummy) {
    const double d2 = dummy * dummy, observed_sq = observed * observed + d2;
    return desired * (observed * previous + d2) / observed_sq
           + d2 * (previous - observed) / sqrt(observed_sq * (desired * desired + d2));
}

static double deformation_distance(double desired, double observed, double dummy) {
    const double D_d = sqrt(desired * desired + dummy * dummy);
    const double D_f = sqrt(observed * observed + dummy * dummy);
    const double radial = square((desired - observed) * (desired + observed) / (D_d + D_f)) / (D_d * D_f);
    const double angular = 0.5 * (square(desired / D_d - observed / D_f)
                                  + square(dummy / D_d - dummy / D_f));
    return sqrt((2.0 + radial) * 2.0 * (radial + angular) + 4.0 * angular);
}

/* ---- eqs. 17-18 (hydrocyl.control.fractional) ----------------------------------------------- */

/* The correctly rounded sum of x[0 .. n-1] (math.fsum's result): the exact sum kept as
   non-overlapping partials, added from the largest down, the last rounding corrected to even. */
static double exact_sum(const double *x, int n) {
    double partials[64], hi = 0.0, lo = 0.0;
    int count = 0, i, j, k;
    for (i = 0; i < n; i++) {
        double value = x[i];
        for (j = 0, k = 0; j < count; j++) {
            double other = partials[j], sum, low;
            if (fabs(value) < fabs(other)) { double swap = value; value = other; other = swap; }
            sum = value + other;
            low = other - (sum - value);
            if (low != 0.0) partials[k++] = low;
            value = sum;
        }
        partials[k] = value;
        count = k + 1;
    }
    if (count == 0) return 0.0;
    hi = partials[--count];
    while (count > 0) {
        const double a = hi, b = partials[--count];
        hi = a + b;
        lo = b - (hi - a);
        if (lo != 0.0) break;
    }
    if (count > 0 && ((lo < 0.0 && partials[count - 1] < 0.0) || (lo > 0.0 && partials[count - 1] > 0.0))) {
        const double twice = lo * 2.0, rounded = hi + twice;
        if (twice == rounded - hi) hi = rounded;
    }
    return hi;
}

/* beta of eq. 18 for |sum of signs| = magnitude, and eq. 17's weights w_1 .. w_count for it in
   memory (kept while the magnitude stays). */
static void order_weights(const ModelVariables *v, int magnitude, int count, double memory[MEMORY_LENGTH]) {
    double *w = memory + MEMORY_WEIGHTS, beta, exponent, gamma_value;
    int s;
    if (memory[MEMORY_WEIGHTS_KEY] == magnitude + 1.0) return;
    beta = (v->A + (magnitude ? pow((double)magnitude, v->gamma) : 0.0)) / (v->A + pow((double)count, v->gamma));
    memory[MEMORY_WEIGHTS_KEY] = magnitude + 1.0;
    memory[MEMORY_WEIGHTS_BETA] = beta;
    if (beta == 1.0) {
        for (s = 0; s < count; s++) w[s] = s == 0 ? 1.0 : 0.0;
    } else {
        exponent = 1.0 - beta;
        gamma_value = tgamma(2.0 - beta);
        for (s = 1; s <= count; s++)
            w[s - 1] = (pow(s * v->delta, exponent) - pow((s - 1) * v->delta, exponent)) / gamma_value;
    }
    /* math.fsum's total (non-overlapping partials of doubles: fewer than 64) */
    memory[MEMORY_WEIGHTS_TOTAL] = exact_sum(w, count);
}

/* sum_s w_s h_s over a ring of count values from its head, newest first (Python's sum()
   order); `first` = 1 starts at w_2 with the newest value (eq. 17 without its newest term) */
static double fractional_value(const double *w, const double *ring, int head, int count, int first) {
    double sum = 0.0;
    int s;
    for (s = first; s < count; s++) sum += w[s] * ring[(head + s - first) % count];
    return sum;
}

static int push(double *ring, double *head_slot, int count, double value) {
    const int head = ((int)*head_slot + count - 1) % count;
    ring[head] = value;
    *head_slot = head;
    return head;
}

/* ---- the control step ----------------------------------------------------------------------- */

static int memory_steps(const ModelVariables *v) {
    const double steps = round(v->memory / v->delta);
    if (steps < 1.0 || steps > MAX_MEMORY_STEPS || fabs(steps * v->delta - v->memory) > 1e-9 * v->memory)
        return 0;
    return (int)steps;
}

void model_update_discrete_state(const ModelVariables *v, double t, double step,
                                 const double x[STATES_LENGTH], double memory[MEMORY_LENGTH],
                                 ModelWarning warning, void *context) {
    const uint64_t k = (uint64_t)memory[MEMORY_STEP];
    const int count = memory_steps(v);
    const double a1 = v->pole_1, a2 = v->pole_2, a3 = v->pole_3;
    const double P = a1 * a2 + a1 * a3 + a2 * a3, D = -(a1 + a2 + a3), I = -a1 * a2 * a3;
    double y, vel, acc, p_A, p_B, desired, observed, commanded, beta, distance, U, delivered;
    (void)x;
    if (!count) {
        if (memory[MEMORY_WARNED] == 0.0)
            warning(context, "memory = %g s must be a whole multiple of delta = %g s of at most %d "
                    "periods: the outputs are NaN", v->memory, v->delta, MAX_MEMORY_STEPS);
        memory[MEMORY_WARNED] = 1.0;
        memory[MEMORY_U] = NAN;
        return;
    }
    if (fabs(step - v->delta) > 1e-9 * v->delta && memory[MEMORY_WARNED] == 0.0) {
        warning(context, "communication step %g s at t = %.9g s is not the control period delta = "
                "%g s: the controller computes as if it were (warned once)", step, t, v->delta);
        memory[MEMORY_WARNED] = 1.0;
    }
    /* the measurements, with the sensor noise of step k (the master loop's order) */
    y = v->y + noise(v, 0, v->position_std, k);
    if (v->position_resolution != 0.0)
        y = v->position_resolution * floor(y / v->position_resolution + 0.5);
    vel = v->v + noise(v, 1, v->velocity_std, k);
    acc = v->a + noise(v, 2, v->acceleration_std, k);
    p_A = v->p_A + noise(v, 3, v->pressure_std, k);
    p_B = v->p_B + noise(v, 4, v->pressure_std, k);

    desired = v->jerk_nom - P * (vel - v->v_nom) - D * (acc - v->a_nom) - I * (y - v->y_nom);
    if (v->jerk_source == JERK_ANALYTIC) {
        observed = v->jerk;
    } else {
        observed = k == 0 ? 0.0 : (acc - memory[MEMORY_PREVIOUS_ACCELERATION]) / v->delta;
        memory[MEMORY_PREVIOUS_ACCELERATION] = acc;
    }
    /* the lock-up count (LockupDetector) */
    if (desired * observed < 0.0 && fabs(observed) > v->lockup_threshold) {
        memory[MEMORY_LOCKUP_RUN] += 1.0;
        if (memory[MEMORY_LOCKUP_RUN] == v->lockup_periods) memory[MEMORY_LOCKUP_EPISODES] += 1.0;
        if (memory[MEMORY_LOCKUP_RUN] > memory[MEMORY_LOCKUP_LONGEST])
            memory[MEMORY_LOCKUP_LONGEST] = memory[MEMORY_LOCKUP_RUN];
    } else {
        memory[MEMORY_LOCKUP_RUN] = 0.0;
    }
    if (v->mode == MODE_NONE) {
        commanded = desired, beta = 1.0, distance = 0.0;
    } else if (v->mode == MODE_FIXED) {
        commanded = deformed_input(desired, observed, memory[MEMORY_PREVIOUS_COMMANDED], v->dummy);
        beta = 1.0, distance = deformation_distance(desired, observed, v->dummy);
    } else {
        double *signs = memory + MEMORY_SIGNS, *w = memory + MEMORY_WEIGHTS;
        const double sign = observed > 0.0 ? 1.0 : (observed < 0.0 ? -1.0 : 0.0);
        const int chead = (int)memory[MEMORY_COMMANDED_HEAD];
        double fractional_desired, fractional_observed, scale;
        int head = (int)memory[MEMORY_HEAD];
        memory[MEMORY_SIGN_SUM] += sign - signs[(head + count - 1) % count];
        head = push(signs, &memory[MEMORY_HEAD], count, sign);
        memory[MEMORY_DESIRED + head] = desired;
        memory[MEMORY_OBSERVED + head] = observed;
        order_weights(v, (int)fabs(memory[MEMORY_SIGN_SUM]), count, memory);
        beta = memory[MEMORY_WEIGHTS_BETA];
        if (beta == 1.0) {
            /* eq. 17's weights are the identity: the derivatives are the newest jerks */
            fractional_desired = desired, fractional_observed = observed, scale = v->dummy;
            commanded = deformed_input(desired, observed, memory[MEMORY_COMMANDED + chead], v->dummy);
        } else {
            const double *commanded_ring = memory + MEMORY_COMMANDED;
            scale = v->dummy_scaling == SCALING_CONSTANT ? v->dummy : v->dummy * memory[MEMORY_WEIGHTS_TOTAL];
            fractional_desired = fractional_value(w, memory + MEMORY_DESIRED, head, count, 0);
            fractional_observed = fractional_value(w, memory + MEMORY_OBSERVED, head, count, 0);
            commanded = deformed_input(fractional_desired, fractional_observed,
                                       fractional_value(w, commanded_ring, chead, count, 0), scale);
            /* the commanded jerk whose history has that value (newest_from_fractional_value) */
            commanded = (commanded - fractional_value(w, commanded_ring, chead, count, 1)) / w[0];
        }
        distance = deformation_distance(fractional_desired, fractional_observed, scale);
    }
    U = valve_signal(v, commanded, y, vel, p_A, p_B, &delivered);
    memory[MEMORY_PREVIOUS_COMMANDED] = delivered;
    if (v->mode == MODE_VARYING)
        push(memory + MEMORY_COMMANDED, &memory[MEMORY_COMMANDED_HEAD], count, delivered);
    memory[MEMORY_JERK_DESIRED] = desired;
    memory[MEMORY_JERK_OBSERVED] = observed;
    memory[MEMORY_JERK_COMMANDED] = commanded;
    memory[MEMORY_BETA] = beta;
    memory[MEMORY_S_MINUS_I_NORM] = distance;
    memory[MEMORY_U] = U;
    memory[MEMORY_STEP] = (double)(k + 1);
}

void model_outputs(const ModelVariables *v, const double x[STATES_LENGTH],
                   const double memory[MEMORY_LENGTH], const double input_derivatives[INPUTS_LENGTH],
                   double out[OUTPUTS_LENGTH]) {
    (void)v, (void)x, (void)input_derivatives;
    out[OUTPUT_U] = memory[MEMORY_U];
    out[OUTPUT_jerk_desired] = memory[MEMORY_JERK_DESIRED];
    out[OUTPUT_jerk_observed] = memory[MEMORY_JERK_OBSERVED];
    out[OUTPUT_jerk_commanded] = memory[MEMORY_JERK_COMMANDED];
    out[OUTPUT_beta] = memory[MEMORY_BETA];
    out[OUTPUT_S_minus_I_norm] = memory[MEMORY_S_MINUS_I_NORM];
    out[OUTPUT_lockup_episodes] = memory[MEMORY_LOCKUP_EPISODES];
    out[OUTPUT_lockup_longest] = memory[MEMORY_LOCKUP_LONGEST];
}

void model_observe(const ModelVariables *v, double t, const double x[STATES_LENGTH],
                   double memory[MEMORY_LENGTH], ModelWarning warning, void *context) {
    (void)v, (void)t, (void)x, (void)memory, (void)warning, (void)context;
}
