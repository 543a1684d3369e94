/* The paper's plant, eqs. 6-13, plus the end stops of docs/reading-the-paper.md#end-stops, with a
 * choice of friction model (docs/friction.md). SI units. */
#include <math.h>

#include "model_interface.h"

/* sgn(0) = 0, so |v| and the Stribeck curve have the one-sided slopes 0 at v = 0. */
static double sgn(double x) { return (double)((x > 0.0) - (x < 0.0)); }

/* sgn(d) sqrt|d|: the turbulent orifice flow of eq. 10. With d_reg > 0, inside |d| < d_reg the
 * odd cubic sqrt(d_reg) (5 s - s^3) / 4, s = d / d_reg, which meets the root's value and slope
 * at |d| = d_reg and has the finite slope 1.25 / sqrt(d_reg) at d = 0, where the root's is
 * infinite (docs/stiff-solver.md). */
static double signed_sqrt(double d, double d_reg) {
    if (fabs(d) < d_reg) {
        const double s = d / d_reg;
        return sqrt(d_reg) * (5.0 - s * s) * s / 4.0;
    }
    return d >= 0.0 ? sqrt(d) : -sqrt(-d);
}

typedef struct {
    double dx[N_STATES];
    double stribeck;    /* exp(-|v| / v_s), the Stribeck curve's decay */
    double g;           /* Stribeck curve g(v) = F_C + F_S stribeck, N (eq. 12) */
    double F_f;         /* friction force of the chosen model, N */
    int stop_active;    /* the end-stop contact pushes (its law is not clipped) */
    int stuck;          /* Karnopp: the piston sticks (v = 0 and the net force within F_C + F_S) */
    double direction;   /* Karnopp slipping: sgn(v), at v = 0 (breakaway) that of the net force */
} Rates;

static FrictionModel friction_model(const ModelVariables *p) {
    return p->friction_model == FRICTION_STRIBECK ? FRICTION_STRIBECK
         : p->friction_model == FRICTION_KARNOPP ? FRICTION_KARNOPP : FRICTION_LUGRE;
}

static double end_stop_force(const ModelVariables *p, double y, double v, int *active) {
    double F_stop = 0.0;
    *active = 0;
    if (y < 0.0) {
        F_stop = -p->k_stop * y - p->d_stop * v;
        *active = F_stop > 0.0;
        F_stop = fmax(F_stop, 0.0);  /* a contact only pushes */
    } else if (y > p->H) {
        F_stop = -p->k_stop * (y - p->H) - p->d_stop * v;
        *active = F_stop < 0.0;
        F_stop = fmin(F_stop, 0.0);
    }
    return F_stop;
}

/* Every force on the piston but friction: pressures, disturbance, end stop (eq. 6), N. */
static double driving_force(const ModelVariables *p, const double x[N_STATES], double F_stop) {
    return (x[STATE_P_A] - x[STATE_P_B] / p->phi) * p->A_A - p->F_d + F_stop;
}

static void rates(const ModelVariables *p, const double x[N_STATES], Rates *r) {
    const double y = x[STATE_Y], v = x[STATE_V], p_A = x[STATE_P_A], p_B = x[STATE_P_B];
    const double z = x[STATE_Z];
    const double U = fmin(fmax(p->U, -p->U_max), p->U_max);  /* the valve saturates */
    const double A_B = p->A_A / p->phi;
    const double V_A = p->V_pipeA + p->A_A * y;               /* eq. 9 */
    const double V_B = p->V_pipeB + A_B * (p->H - y);
    /* eq. 10: U >= 0 connects A to the pump and B to the tank, U < 0 the other way round */
    const double a1 = U >= 0.0 ? signed_sqrt(p->p_0 - p_A, p->dp_reg)
                               : signed_sqrt(p_A - p->p_r, p->dp_reg);
    const double a2 = U >= 0.0 ? signed_sqrt(p_B - p->p_r, p->dp_reg)
                               : signed_sqrt(p->p_0 - p_B, p->dp_reg);
    const FrictionModel model = friction_model(p);
    const double F_stop = end_stop_force(p, y, v, &r->stop_active);
    double dz = 0.0, F_drive;
    int i;

    r->stribeck = exp(-fabs(v) / p->v_s);
    r->g = p->F_C + p->F_S * r->stribeck;                     /* eq. 12 */
    r->stuck = 0;
    r->direction = 0.0;
    switch (model) {
    case FRICTION_LUGRE:
        dz = v - p->sigma_0 * fabs(v) * z / r->g;
        r->F_f = p->sigma_0 * z + p->sigma_1 * dz + p->F_v * v;   /* eq. 13 */
        break;
    case FRICTION_STRIBECK: /* sgn(v) regularised: tanh(v / v_reg) */
        r->F_f = r->g * tanh(v / p->v_reg) + p->F_v * v;
        break;
    case FRICTION_KARNOPP:
        F_drive = driving_force(p, x, F_stop);
        r->stuck = v == 0.0 && fabs(F_drive) <= p->F_C + p->F_S;
        r->direction = v != 0.0 ? sgn(v) : sgn(F_drive);
        /* sticking, friction holds the net force; slipping, g(v) sgn(v) + F_v v, where at
           breakaway from v = 0 it opposes the net force */
        r->F_f = r->stuck ? F_drive : r->g * r->direction + p->F_v * v;
        break;
    }

    r->dx[STATE_Y] = v;
    r->dx[STATE_V] = r->stuck ? 0.0
                   : ((p_A - p_B / p->phi) * p->A_A - r->F_f - p->F_d + F_stop) / p->m; /* eq. 6 */
    r->dx[STATE_P_A] = p->E_oil / V_A * (-p->A_A * v + p->B_v * p->K_v * a1 * U);      /* eq. 7 */
    r->dx[STATE_P_B] = p->E_oil / V_B * (A_B * v - p->B_v * p->K_v * a2 * U);          /* eq. 8 */
    r->dx[STATE_Z] = dz;
    if (!(V_A > 0.0 && V_B > 0.0))
        for (i = 0; i < N_STATES; i++) r->dx[i] = NAN;
}

void model_derivatives(const ModelVariables *p, const double x[N_STATES], double dx[N_STATES]) {
    Rates r;
    int i;
    rates(p, x, &r);
    for (i = 0; i < N_STATES; i++) dx[i] = r.dx[i];
}

/* jerk = d/dt of eq. 6 with F_d held constant: chain rule through p_A, p_B (eqs. 7, 8), the
 * friction law and the end-stop law. */
void model_algebraics(const ModelVariables *p, const double x[N_STATES], ModelAlgebraics *out) {
    const double v = x[STATE_V], z = x[STATE_Z];
    Rates r;
    double a, dz, s, d_abs_v, dg, d_w, ddz, dF_f = 0.0, dF_stop = 0.0, sech;

    rates(p, x, &r);
    a = r.dx[STATE_V];
    dz = r.dx[STATE_Z];
    s = sgn(v);
    dg = -(p->F_S / p->v_s) * r.stribeck * s * a;
    switch (friction_model(p)) {
    case FRICTION_LUGRE:
        d_abs_v = s * a;
        /* w = |v| z / g(v), so dz/dt = v - sigma_0 w */
        d_w = (d_abs_v * z + fabs(v) * dz) / r.g - fabs(v) * z * dg / (r.g * r.g);
        ddz = a - p->sigma_0 * d_w;
        dF_f = p->sigma_0 * dz + p->sigma_1 * ddz + p->F_v * a;
        break;
    case FRICTION_STRIBECK:
        sech = 1.0 / cosh(v / p->v_reg);
        dF_f = dg * tanh(v / p->v_reg) + r.g * sech * sech * a / p->v_reg + p->F_v * a;
        break;
    case FRICTION_KARNOPP:
        /* sticking: a is held at 0, so is the jerk (below); slipping: d/dt (g(v) d + F_v v)
           with d = direction, d|v|/dt = d a also at breakaway from v = 0 */
        dF_f = -(p->F_S / p->v_s) * r.stribeck * a + p->F_v * a;
        break;
    }
    if (r.stop_active) dF_stop = -p->k_stop * v - p->d_stop * a;

    out->a = a;
    out->jerk = r.stuck ? 0.0
              : ((r.dx[STATE_P_A] - r.dx[STATE_P_B] / p->phi) * p->A_A - dF_f + dF_stop) / p->m;
    out->F_f = r.F_f;
}

int model_has_state_events(const ModelVariables *p) { return friction_model(p) == FRICTION_KARNOPP; }

double model_state_event_indicator(const ModelVariables *p, const double x[N_STATES]) {
    int active;
    double F_drive;
    if (!model_has_state_events(p)) return 1.0;
    F_drive = driving_force(p, x, end_stop_force(p, x[STATE_Y], x[STATE_V], &active));
    return fmax(fabs(x[STATE_V]) / p->dv_stick - 1.0, fabs(F_drive) / (p->F_C + p->F_S) - 1.0);
}

int model_apply_state_event(const ModelVariables *p, double x[N_STATES]) {
    if (!(model_state_event_indicator(p, x) < 0.0 && x[STATE_V] != 0.0)) return 0;
    x[STATE_V] = 0.0;
    return 1;
}

void model_start_state(const ModelVariables *p, double x[N_STATES]) {
    x[STATE_Y] = p->y_start;
    x[STATE_V] = p->v_start;
    x[STATE_P_A] = p->p_A_start;
    x[STATE_P_B] = p->p_B_start;
    x[STATE_Z] = p->z_start;
}

/* The jerk of model_algebraics holds F_d constant; a varying F_d adds its term of d/dt eq. 6. */
void model_outputs(const ModelVariables *p, const double x[N_STATES],
                   const double memory[MODEL_N_MEMORY], const double input_derivatives[N_INPUTS],
                   double out[N_OUTPUTS]) {
    ModelAlgebraics algebraics;
    (void)memory;
    model_algebraics(p, x, &algebraics);
    out[OUTPUT_y] = x[STATE_Y];
    out[OUTPUT_v] = x[STATE_V];
    out[OUTPUT_a] = algebraics.a;
    out[OUTPUT_jerk] = algebraics.jerk - input_derivatives[INPUT_F_d] / p->m;
    out[OUTPUT_p_A] = x[STATE_P_A];
    out[OUTPUT_p_B] = x[STATE_P_B];
    out[OUTPUT_F_f] = algebraics.F_f;
    out[OUTPUT_z] = x[STATE_Z];
}

/* The branches of rates(): the end-stop contacts at y = 0 and y = H, the valve's direction and
 * Karnopp's stick. */
void model_event_indicators(const ModelVariables *p, const double x[N_STATES],
                            double indicators[N_EVENT_INDICATORS]) {
    indicators[EVENT_STOP_A] = x[STATE_Y];
    indicators[EVENT_STOP_B] = p->H - x[STATE_Y];
    indicators[EVENT_VALVE] = p->U;
    indicators[EVENT_STICK] = model_state_event_indicator(p, x);
}

/* Warn once per excursion of a chamber pressure below 0 Pa: the model (constant E_oil, eqs. 7-8)
   does not know cavitation, so the run has left its range. */
void model_observe(const ModelVariables *p, double t, const double x[N_STATES],
                   double memory[MODEL_N_MEMORY], ModelWarning warning, void *context) {
    const int states[MODEL_N_MEMORY] = { STATE_P_A, STATE_P_B };
    const char *const names[MODEL_N_MEMORY] = { "p_A", "p_B" };
    int i;
    (void)p;
    for (i = 0; i < MODEL_N_MEMORY; i++) {
        const double pressure = x[states[i]];
        const int below = pressure < 0.0;
        if (below && memory[i] == 0.0)
            warning(context, "%s = %g Pa < 0 Pa at t = %.9g s: cavitation, the run has left the "
                    "model's range (pressures are not clipped)", names[i], pressure, t);
        memory[i] = below ? 1.0 : 0.0;
    }
}

/* A continuous model: nothing is sampled. */
void model_update_discrete_state(const ModelVariables *p, double t, double step,
                                 const double x[N_STATES], double memory[MODEL_N_MEMORY],
                                 ModelWarning warning, void *context) {
    (void)p, (void)t, (void)step, (void)x, (void)memory, (void)warning, (void)context;
}
