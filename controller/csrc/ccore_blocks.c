/*
 * ccore_blocks.c -- the library's identity (ABI version, layout table) and the building
 * blocks every controller uses: the sign functions of Remark 5 and the smallest
 * eigenvalue of a symmetric 4x4 matrix (the excitation lambda_min(P) of Remark 4).
 */
#include <math.h>

#include "ccore_internal.h"

#define CC_NAME(name, value) #name,
#define CC_VALUE(name, value) value,
static const char *const cc_layout_names[] = {CC_LAYOUT(CC_NAME)};
static const int cc_layout_values[] = {CC_LAYOUT(CC_VALUE)};
#undef CC_NAME
#undef CC_VALUE

int cc_abi_version(void) { return CC_ABI_VERSION; }

int cc_layout(const char **names, int *values, int capacity)
{
    const int count = (int)(sizeof cc_layout_values / sizeof cc_layout_values[0]);
    for (int i = 0; i < count && i < capacity; ++i) {
        names[i] = cc_layout_names[i];
        values[i] = cc_layout_values[i];
    }
    return count;
}

double cc_sign(double y, int kind, double b, double eps)
{
    if (kind == CC_SIGN_SMOOTH) {
        return tanh(0.5 * b * y); /* (1 - exp(-b y)) / (1 + exp(-b y)) */
    }
    if (kind == CC_SIGN_SIGN) {
        if (y > 0.0) {
            return 1.0;
        }
        if (y < 0.0) {
            return -1.0;
        }
        return 0.0;
    }
    if (kind == CC_SIGN_SAT) {
        const double v = y / eps;
        if (v > 1.0) {
            return 1.0;
        }
        if (v < -1.0) {
            return -1.0;
        }
        return v;
    }
    return tanh(y / eps); /* CC_SIGN_TANH */
}

/*
 * Cyclic Jacobi rotations until the off-diagonal part is below 1e-15 of the matrix's
 * Frobenius norm (quadratic convergence: a handful of sweeps, 30 at most); cheaper than
 * a LAPACK call for a 4x4 inside a per-step function. The same rotations, in the same
 * order, as controller/kernels.py's sym4_min_eigenvalue.
 */
double cc_sym4_min_eigenvalue(const double *m)
{
    double a[4][4];
    double frob = 0.0;
    for (int i = 0; i < 4; ++i) {
        for (int j = 0; j < 4; ++j) {
            const double v = 0.5 * (m[4 * i + j] + m[4 * j + i]);
            a[i][j] = v;
            frob += v * v;
        }
    }
    const double tiny = 1e-30 * frob + 1e-300;
    for (int sweep = 0; sweep < 30; ++sweep) {
        double off = 0.0;
        for (int p = 0; p < 3; ++p) {
            for (int q = p + 1; q < 4; ++q) {
                off += a[p][q] * a[p][q];
            }
        }
        if (off <= tiny) {
            break;
        }
        for (int p = 0; p < 3; ++p) {
            for (int q = p + 1; q < 4; ++q) {
                const double apq = a[p][q];
                if (apq == 0.0) {
                    continue;
                }
                const double theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                double t = 1.0 / (fabs(theta) + sqrt(theta * theta + 1.0));
                if (theta < 0.0) {
                    t = -t;
                }
                const double c = 1.0 / sqrt(t * t + 1.0);
                const double s = t * c;
                for (int k = 0; k < 4; ++k) {
                    const double akp = a[k][p];
                    const double akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for (int k = 0; k < 4; ++k) {
                    const double apk = a[p][k];
                    const double aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    double smallest = a[0][0];
    for (int i = 1; i < 4; ++i) {
        if (a[i][i] < smallest) {
            smallest = a[i][i];
        }
    }
    return smallest;
}
