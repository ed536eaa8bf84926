/*
 * CartPendulum physics; see model.h. Only equations and value checks live here.
 */
#include "model.h"

#include <math.h>
#include <stdio.h>

/* model_get_float64 indexes the derivatives by value reference. */
_Static_assert(VR_der_theta - VR_der_d == STATE_THETA && VR_der_d_dot - VR_der_d == STATE_D_DOT &&
               VR_der_theta_dot - VR_der_d == STATE_THETA_DOT,
               "derivative value references must be consecutive in state order");

void model_set_defaults(ModelData *model) {
    model->Mc = START_Mc;
    model->Mp = START_Mp;
    model->lg = START_lg;
    model->Ir = START_Ir;
    model->eta_c = START_eta_c;
    model->eta_p = START_eta_p;
    model->g = START_g;
    model->linearized = START_linearized;
    model->rk_tolerance = START_rk_tolerance;
    model->u = START_u;
    model->F_dist = START_F_dist;
    model->tau_dist = START_tau_dist;
    model->x[STATE_D] = START_d;
    model->x[STATE_THETA] = START_theta;
    model->x[STATE_D_DOT] = START_d_dot;
    model->x[STATE_THETA_DOT] = START_theta_dot;
}

/*
 * Eq. (1): M(theta) [d''; theta''] = [u + F_dist - eta_c d' + Mp lg theta'^2 sin(theta);
 *                                     tau_dist - eta_p theta' - Mp g lg sin(theta)]
 * with M = [[Mc + Mp, Mp lg cos(theta)], [Mp lg cos(theta), Ir + Mp lg^2]],
 * solved by Cramer's rule. det M >= (Mc + Mp) Ir + Mc Mp lg^2 > 0 for valid parameters.
 */
static void nonlinear_accelerations(const ModelData *m, const double x[N_STATES],
                                    double *d_ddot, double *theta_ddot) {
    const double theta = x[STATE_THETA];
    const double d_dot = x[STATE_D_DOT];
    const double theta_dot = x[STATE_THETA_DOT];
    const double s = sin(theta);
    const double c = cos(theta);
    const double m11 = m->Mc + m->Mp;
    const double m12 = m->Mp * m->lg * c;
    const double m22 = m->Ir + m->Mp * m->lg * m->lg;
    const double r1 = m->u + m->F_dist - m->eta_c * d_dot + m->Mp * m->lg * theta_dot * theta_dot * s;
    const double r2 = m->tau_dist - m->eta_p * theta_dot - m->Mp * m->g * m->lg * s;
    const double det = m11 * m22 - m12 * m12;
    *d_ddot = (m22 * r1 - m12 * r2) / det;
    *theta_ddot = (m11 * r2 - m12 * r1) / det;
}

/*
 * Eq. (2) in the form of plant.md: D x'' + V x' + J x = G (u + F_dist) + H tau_dist with
 * D = (Mc + Mp) Ir + Mp Mc lg^2, G = [Mp lg^2 + Ir; -Mp lg], H = [-Mp lg; Mc + Mp],
 * V = [[eta_c (Mp lg^2 + Ir), -eta_p Mp lg], [-eta_c Mp lg, eta_p (Mc + Mp)]],
 * J = [[0, -Mp^2 lg^2 g], [0, (Mp + Mc) Mp g lg]].
 * H is the adjugate's second column, the disturbance-torque counterpart of G.
 */
static void linear_accelerations(const ModelData *m, const double x[N_STATES],
                                 double *d_ddot, double *theta_ddot) {
    const double theta = x[STATE_THETA];
    const double d_dot = x[STATE_D_DOT];
    const double theta_dot = x[STATE_THETA_DOT];
    const double Mp = m->Mp, Mc = m->Mc, lg = m->lg, Ir = m->Ir, g = m->g;
    const double D = (Mc + Mp) * Ir + Mp * Mc * lg * lg;
    const double force = m->u + m->F_dist;
    const double G1 = Mp * lg * lg + Ir, G2 = -Mp * lg;
    const double H1 = -Mp * lg, H2 = Mc + Mp;
    const double V11 = m->eta_c * (Mp * lg * lg + Ir), V12 = -m->eta_p * Mp * lg;
    const double V21 = -m->eta_c * Mp * lg, V22 = m->eta_p * (Mc + Mp);
    const double J12 = -Mp * Mp * lg * lg * g, J22 = (Mp + Mc) * Mp * g * lg;
    *d_ddot = (G1 * force + H1 * m->tau_dist - V11 * d_dot - V12 * theta_dot - J12 * theta) / D;
    *theta_ddot = (G2 * force + H2 * m->tau_dist - V21 * d_dot - V22 * theta_dot - J22 * theta) / D;
}

void model_derivatives(const ModelData *model, const double x[N_STATES], double dx[N_STATES]) {
    dx[STATE_D] = x[STATE_D_DOT];
    dx[STATE_THETA] = x[STATE_THETA_DOT];
    if (model->linearized) {
        linear_accelerations(model, x, &dx[STATE_D_DOT], &dx[STATE_THETA_DOT]);
    } else {
        nonlinear_accelerations(model, x, &dx[STATE_D_DOT], &dx[STATE_THETA_DOT]);
    }
}

VariableKind model_variable_kind(unsigned int vr) {
    switch (vr) {
#ifdef VR_time /* declared in FMI 3.0 only (fmu/variables.toml: fmi_versions) */
    case VR_time:
        return KIND_INDEPENDENT;
#endif
    case VR_Mc: case VR_Mp: case VR_lg: case VR_Ir: case VR_eta_c: case VR_eta_p: case VR_g:
    case VR_linearized: case VR_rk_tolerance:
        return KIND_PARAMETER;
    case VR_u: case VR_F_dist: case VR_tau_dist:
        return KIND_INPUT;
    case VR_d: case VR_theta: case VR_d_dot: case VR_theta_dot:
        return KIND_STATE;
    case VR_der_d: case VR_der_theta: case VR_der_d_dot: case VR_der_theta_dot:
        return KIND_DERIVATIVE;
    default:
        return KIND_UNKNOWN;
    }
}

const char *model_variable_name(unsigned int vr) {
    switch (vr) {
#ifdef VR_time
    case VR_time: return "time";
#endif
    case VR_Mc: return "Mc";
    case VR_Mp: return "Mp";
    case VR_lg: return "lg";
    case VR_Ir: return "Ir";
    case VR_eta_c: return "eta_c";
    case VR_eta_p: return "eta_p";
    case VR_g: return "g";
    case VR_linearized: return "linearized";
    case VR_rk_tolerance: return "rk_tolerance";
    case VR_u: return "u";
    case VR_F_dist: return "F_dist";
    case VR_tau_dist: return "tau_dist";
    case VR_d: return "d";
    case VR_theta: return "theta";
    case VR_d_dot: return "d_dot";
    case VR_theta_dot: return "theta_dot";
    case VR_der_d: return "der(d)";
    case VR_der_theta: return "der(theta)";
    case VR_der_d_dot: return "der(d_dot)";
    case VR_der_theta_dot: return "der(theta_dot)";
    default: return "?";
    }
}

const char *model_state_name(int i) {
    static const char *const names[N_STATES] = {"d", "theta", "d_dot", "theta_dot"};
    return (i >= 0 && i < N_STATES) ? names[i] : "?";
}

const char *model_derivative_name(int i) {
    static const char *const names[N_STATES] = {"der(d)", "der(theta)", "der(d_dot)", "der(theta_dot)"};
    return (i >= 0 && i < N_STATES) ? names[i] : "?";
}

/* The bounds are the model description's min/max (MIN_x, MAX_x of config.h, from variables.toml). */
static ModelStatus require_within(const char *name, double value, double min, double max, const char *meaning,
                                  char *message, size_t message_size) {
    if (value < min || value > max) {
        snprintf(message, message_size, "%s = %g %s (allowed: [%g, %g])", name, value, meaning, min, max);
        return MODEL_BAD_VALUE;
    }
    return MODEL_OK;
}

ModelStatus model_check_float64(unsigned int vr, double value, char *message, size_t message_size) {
    const char *name = model_variable_name(vr);
    if (!isfinite(value)) {
        snprintf(message, message_size, "%s = %g is not finite; expected a finite number", name, value);
        return MODEL_BAD_VALUE;
    }
    switch (vr) {
    case VR_Mc: return require_within(name, value, MIN_Mc, INFINITY, "must be positive", message, message_size);
    case VR_Mp: return require_within(name, value, MIN_Mp, INFINITY, "must be positive", message, message_size);
    case VR_lg: return require_within(name, value, MIN_lg, INFINITY, "must be positive", message, message_size);
    case VR_Ir: return require_within(name, value, MIN_Ir, INFINITY, "must be positive", message, message_size);
    case VR_eta_c:
        return require_within(name, value, MIN_eta_c, INFINITY, "must not be negative", message, message_size);
    case VR_eta_p:
        return require_within(name, value, MIN_eta_p, INFINITY, "must not be negative", message, message_size);
    case VR_g: return require_within(name, value, MIN_g, INFINITY, "must not be negative", message, message_size);
    case VR_rk_tolerance:
        return require_within(name, value, MIN_rk_tolerance, MAX_rk_tolerance, "is out of range", message,
                              message_size);
    default:
        return MODEL_OK;
    }
}

ModelStatus model_set_float64(ModelData *model, unsigned int vr, double value,
                              char *message, size_t message_size) {
    const VariableKind kind = model_variable_kind(vr);
    if (kind == KIND_UNKNOWN || vr == VR_linearized) {
        return MODEL_UNKNOWN_VR;
    }
    if (kind == KIND_INDEPENDENT || kind == KIND_DERIVATIVE) {
        return MODEL_NOT_SETTABLE;
    }
    const ModelStatus status = model_check_float64(vr, value, message, message_size);
    if (status != MODEL_OK) {
        return status;
    }
    switch (vr) {
    case VR_Mc: model->Mc = value; break;
    case VR_Mp: model->Mp = value; break;
    case VR_lg: model->lg = value; break;
    case VR_Ir: model->Ir = value; break;
    case VR_eta_c: model->eta_c = value; break;
    case VR_eta_p: model->eta_p = value; break;
    case VR_g: model->g = value; break;
    case VR_d: model->x[STATE_D] = value; break;
    case VR_theta: model->x[STATE_THETA] = value; break;
    case VR_d_dot: model->x[STATE_D_DOT] = value; break;
    case VR_theta_dot: model->x[STATE_THETA_DOT] = value; break;
    case VR_rk_tolerance: model->rk_tolerance = value; break;
    case VR_u: model->u = value; break;
    case VR_F_dist: model->F_dist = value; break;
    case VR_tau_dist: model->tau_dist = value; break;
    default: return MODEL_UNKNOWN_VR;
    }
    return MODEL_OK;
}

ModelStatus model_get_float64(const ModelData *model, unsigned int vr, double *value) {
    double dx[N_STATES];
    switch (vr) {
    case VR_Mc: *value = model->Mc; break;
    case VR_Mp: *value = model->Mp; break;
    case VR_lg: *value = model->lg; break;
    case VR_Ir: *value = model->Ir; break;
    case VR_eta_c: *value = model->eta_c; break;
    case VR_eta_p: *value = model->eta_p; break;
    case VR_g: *value = model->g; break;
    case VR_rk_tolerance: *value = model->rk_tolerance; break;
    case VR_u: *value = model->u; break;
    case VR_F_dist: *value = model->F_dist; break;
    case VR_tau_dist: *value = model->tau_dist; break;
    case VR_d: *value = model->x[STATE_D]; break;
    case VR_theta: *value = model->x[STATE_THETA]; break;
    case VR_d_dot: *value = model->x[STATE_D_DOT]; break;
    case VR_theta_dot: *value = model->x[STATE_THETA_DOT]; break;
    case VR_der_d: case VR_der_theta: case VR_der_d_dot: case VR_der_theta_dot:
        model_derivatives(model, model->x, dx);
        *value = dx[vr - VR_der_d];
        break;
    default:
        return MODEL_UNKNOWN_VR;
    }
    return MODEL_OK;
}

ModelStatus model_set_boolean(ModelData *model, unsigned int vr, bool value) {
    if (vr != VR_linearized) {
        return MODEL_UNKNOWN_VR;
    }
    model->linearized = value;
    return MODEL_OK;
}

ModelStatus model_get_boolean(const ModelData *model, unsigned int vr, bool *value) {
    if (vr != VR_linearized) {
        return MODEL_UNKNOWN_VR;
    }
    *value = model->linearized;
    return MODEL_OK;
}

int model_first_nonfinite(const double *values, int n) {
    for (int i = 0; i < n; i++) {
        if (!isfinite(values[i])) {
            return i;
        }
    }
    return -1;
}
