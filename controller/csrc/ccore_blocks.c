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
 * a LAPACK call for a 4x4 inside a per-step function, and accurate in absolute terms
 * for the nearly singular memory matrix P of the estimator. Each rotation updates only
 * what it changes (Numerical Recipes' jacobi): the two diagonal entries by t a_pq and the
 * four off-diagonal entries of the other rows and columns, on the upper triangle (a
 * fifth less of the proposed controller's per-step cost, which is mostly this function).
 */
double cc_sym4_min_eigenvalue(const double *m)
{
    double a[4][4]; /* upper triangle used: a[p][q], p < q */
    double d[4];
    double frob = 0.0;
    for (int i = 0; i < 4; ++i) {
        for (int j = 0; j < 4; ++j) {
            const double v = 0.5 * (m[4 * i + j] + m[4 * j + i]);
            a[i][j] = v;
            frob += v * v;
        }
        d[i] = a[i][i];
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
                const double theta = (d[q] - d[p]) / (2.0 * apq);
                /* t = sgn(theta) / (|theta| + sqrt(theta^2 + 1)); 1 / (2 theta) where theta^2 would overflow */
                double t = fabs(theta) > 1e150 ? 0.5 / fabs(theta) : 1.0 / (fabs(theta) + sqrt(theta * theta + 1.0));
                if (theta < 0.0) {
                    t = -t;
                }
                const double c = 1.0 / sqrt(t * t + 1.0);
                const double s = t * c;
                d[p] -= t * apq;
                d[q] += t * apq;
                a[p][q] = 0.0;
                for (int r = 0; r < 4; ++r) {
                    if (r == p || r == q) {
                        continue;
                    }
                    double *arp = r < p ? &a[r][p] : &a[p][r];
                    double *arq = r < q ? &a[r][q] : &a[q][r];
                    const double x = *arp;
                    const double y = *arq;
                    *arp = c * x - s * y;
                    *arq = s * x + c * y;
                }
            }
        }
    }
    double smallest = d[0];
    for (int i = 1; i < 4; ++i) {
        if (d[i] < smallest) {
            smallest = d[i];
        }
    }
    return smallest;
}
