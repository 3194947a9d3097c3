/* The 2-DOF manipulator plant of Section 5: M(q), Coriolis vector, G(q), stick-slip friction,
 * the RK4 communication step (co-simulation) and the derivatives, event indicators and event
 * update (model exchange).  Line by line the algorithm of fmus/shared/arm.py and plant.py;
 * docs/equations.md documents the formulas (R6, R7, R9).
 */
#include <math.h>
#include <string.h>

#include "arm_plant.h"

#define N N_JOINTS

static int sign(double x) { return (x > 0.0) - (x < 0.0); }

void plant_defaults(Plant *s) {
    memset(s, 0, sizeof *s);
    params_defaults(&s->p);
    plant_initialize(s);
}

/* --- arm.py ------------------------------------------------------------------------------ */
static void inertia(const double q[N], const Params *p, double m[N][N]) {
    double c2 = cos(q[1]);
    double m2 = p->m2, l1 = p->l1, l2 = p->l2;
    double m12 = m2 * l2 * l2 + m2 * l1 * l2 * c2;
    m[0][0] = (p->m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2.0 * m2 * l1 * l2 * c2 + p->J1;
    m[0][1] = m12;
    m[1][0] = m12;
    m[1][1] = m2 * l2 * l2 + p->J2;
}

static void coriolis(const double q[N], const double dq[N], const Params *p, double c[N]) {
    double h = p->m2 * p->l1 * p->l2 * sin(q[1]);
    c[0] = -h * (2.0 * dq[0] * dq[1] + dq[1] * dq[1]);
    c[1] = h * dq[0] * dq[0];
}

static void gravity(const double q[N], const Params *p, double g[N]) {
    double g2 = p->m2 * p->g * p->l2 * cos(q[0] + q[1]);
    g[0] = (p->m1 + p->m2) * p->g * p->l1 * cos(q[0]) + g2;
    g[1] = g2;
}

static void sliding_friction(const double dq[N], const int direction[N], const Params *p, double f[N]) {
    for (int i = 0; i < N; i++)
        f[i] = -p->eta_v[i] * dq[i] - p->mu_c[i] * (double)direction[i];
}

/* linalg.solve: Gaussian elimination with partial pivoting on the n x n system a x = b. */
static int solve(int n, double a[N][N], double b[N], double x[N]) {
    double m[N][N + 1];
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) m[i][j] = a[i][j];
        m[i][n] = b[i];
    }
    for (int k = 0; k < n; k++) {
        int p = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(m[i][k]) > fabs(m[p][k])) p = i;
        if (m[p][k] == 0.0) return -1;
        for (int j = 0; j <= n; j++) { double t = m[k][j]; m[k][j] = m[p][j]; m[p][j] = t; }
        for (int i = k + 1; i < n; i++) {
            double f = m[i][k] / m[k][k];
            if (f != 0.0)
                for (int j = k; j <= n; j++) m[i][j] -= f * m[k][j];
        }
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = 0.0;
        for (int j = i + 1; j < n; j++) s += m[i][j] * x[j];
        x[i] = (m[i][n] - s) / m[i][i];
    }
    return 0;
}

/* --- plant.py ------------------------------------------------------------------------------ */
/* Joint accelerations and the friction torque acting, for fixed friction modes. */
static int accelerations(const double q[N], const double dq[N], const int mode[N], const double tau[N],
                         const Params *p, double ddq[N], double friction[N]) {
    double m[N][N], c[N], g[N], rest[N];
    int free[N], nf = 0;
    inertia(q, p, m);
    coriolis(q, dq, p, c);
    gravity(q, p, g);
    for (int i = 0; i < N; i++) rest[i] = tau[i] - c[i] - g[i];
    sliding_friction(dq, mode, p, friction);
    for (int i = 0; i < N; i++) {
        ddq[i] = 0.0;
        if (mode[i] != 0) free[nf++] = i;
    }
    if (nf > 0) {
        double a[N][N], b[N], x[N];
        for (int k = 0; k < nf; k++) {
            for (int l = 0; l < nf; l++) a[k][l] = m[free[k]][free[l]];
            b[k] = rest[free[k]] + friction[free[k]];
        }
        if (solve(nf, a, b, x) != 0) return -1;
        for (int k = 0; k < nf; k++) ddq[free[k]] = x[k];
    }
    for (int i = 0; i < N; i++) {
        if (mode[i] == 0) {
            double s = 0.0;
            for (int k = 0; k < nf; k++) s += m[i][free[k]] * ddq[free[k]];
            friction[i] = s - rest[i];
        }
    }
    return 0;
}

/* Modes consistent with the state: joints at rest stick unless holding needs more than mu_c.
 * With at_limit, a joint that needs exactly mu_c breaks away too: at a state event the root
 * finder may stop where the break-away indicator mu_c - |holding torque| is exactly 0, and a
 * joint kept stuck there would never see its indicator cross zero again. */
static int settle(const double q[N], const double dq[N], const double tau[N], const Params *p, int mode[N],
                  int at_limit) {
    double ddq[N], friction[N];
    for (int i = 0; i < N; i++) mode[i] = sign(dq[i]);
    for (;;) {
        if (accelerations(q, dq, mode, tau, p, ddq, friction) != 0) return -1;
        double excess = 0.0;
        int worst = -1;
        for (int i = 0; i < N; i++) {
            double over = fabs(friction[i]) - p->mu_c[i];
            if (mode[i] == 0 && (over > excess || (at_limit && worst < 0 && over == 0.0 && friction[i] != 0.0))) {
                excess = over;
                worst = i;
            }
        }
        if (worst < 0) return 0;
        mode[worst] = -sign(friction[worst]);
    }
}

/* plant.settle_modes of the Python plant, exactly. */
static int settle_modes(const double q[N], const double dq[N], const double tau[N], const Params *p, int mode[N]) {
    return settle(q, dq, tau, p, mode, 0);
}

static int rk4(const double q[N], const double dq[N], const int mode[N], const double tau[N], double h,
               const Params *p, double q1[N], double v1[N]) {
    double k1v[N], k2v[N], k3v[N], k4v[N], k2q[N], k3q[N], k4q[N], qq[N], f[N];
    const double *k1q = dq;
    if (accelerations(q, dq, mode, tau, p, k1v, f) != 0) return -1;
    for (int i = 0; i < N; i++) { qq[i] = q[i] + 0.5 * h * k1q[i]; k2q[i] = dq[i] + 0.5 * h * k1v[i]; }
    if (accelerations(qq, k2q, mode, tau, p, k2v, f) != 0) return -1;
    for (int i = 0; i < N; i++) { qq[i] = q[i] + 0.5 * h * k2q[i]; k3q[i] = dq[i] + 0.5 * h * k2v[i]; }
    if (accelerations(qq, k3q, mode, tau, p, k3v, f) != 0) return -1;
    for (int i = 0; i < N; i++) { qq[i] = q[i] + h * k3q[i]; k4q[i] = dq[i] + h * k3v[i]; }
    if (accelerations(qq, k4q, mode, tau, p, k4v, f) != 0) return -1;
    double h6 = h / 6.0;
    for (int i = 0; i < N; i++) {
        q1[i] = q[i] + h6 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]);
        v1[i] = dq[i] + h6 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
    }
    return 0;
}

/* One sub-step: RK4 in fixed modes, stopping a sliding joint exactly where its velocity reverses. */
static int substep(double q[N], double dq[N], const double tau[N], double h, const Params *p) {
    double remaining = h, q1[N], v1[N], qc[N], vc[N];
    int mode[N];
    for (int event = 0; event < MAX_EVENTS_PER_SUBSTEP; event++) {
        if (settle_modes(q, dq, tau, p, mode) != 0) return -1;
        if (rk4(q, dq, mode, tau, remaining, p, q1, v1) != 0) return -1;
        int i = -1;
        double earliest = 0.0;
        for (int j = 0; j < N; j++) {   /* the earliest reversed joint, first of equals */
            if (mode[j] != 0 && dq[j] * mode[j] > 0.0 && v1[j] * mode[j] < 0.0) {
                double key = dq[j] / (dq[j] - v1[j]);
                if (i < 0 || key < earliest) { i = j; earliest = key; }
            }
        }
        if (i < 0) {
            memcpy(q, q1, sizeof q1);
            memcpy(dq, v1, sizeof v1);
            return 0;
        }
        /* regula falsi (Illinois) on the step length for the zero crossing of dq[i] */
        double a = 0.0, fa = dq[i], b = remaining, fb = v1[i], t = 0.0;
        for (int it = 0; it < CROSSING_ITERATIONS; it++) {
            t = (a * fb - b * fa) / (fb - fa);
            if (rk4(q, dq, mode, tau, t, p, qc, vc) != 0) return -1;
            double ft = vc[i];
            if (fabs(ft) <= 1e-13 * fabs(dq[i])) break;
            if (ft * fb < 0.0) { a = b; fa = fb; }
            else fa *= 0.5;
            b = t;
            fb = ft;
        }
        vc[i] = 0.0;
        memcpy(q, qc, sizeof qc);
        memcpy(dq, vc, sizeof vc);
        remaining = remaining - t;
        if (remaining <= 0.0) return 0;
    }
    if (settle_modes(q, dq, tau, p, mode) != 0) return -1;
    if (rk4(q, dq, mode, tau, remaining, p, q1, v1) != 0) return -1;
    memcpy(q, q1, sizeof q1);
    memcpy(dq, v1, sizeof v1);
    return 0;
}

void plant_initialize(Plant *s) {
    for (int i = 0; i < N; i++) {
        s->q[i] = s->p.q0[i];
        s->dq[i] = s->p.dq0[i];
        s->mode[i] = sign(s->dq[i]);
        s->tau_event[i] = s->tau[i];
    }
    sliding_friction(s->dq, s->mode, &s->p, s->tau_f);
}

int plant_step(Plant *s, double h) {
    double hs = h / s->p.n_substeps, ddq[N];
    for (int k = 0; k < s->p.n_substeps; k++)
        if (substep(s->q, s->dq, s->tau, hs, &s->p) != 0) return -1;
    if (settle_modes(s->q, s->dq, s->tau, &s->p, s->mode) != 0) return -1;
    return accelerations(s->q, s->dq, s->mode, s->tau, &s->p, ddq, s->tau_f);
}

/* --- model exchange ------------------------------------------------------------------------ */
int plant_derivatives(const Plant *s, double dx[2 * N]) {
    double f[N];
    for (int i = 0; i < N; i++) dx[i] = s->dq[i];
    return accelerations(s->q, s->dq, s->mode, s->tau, &s->p, dx + N, f);
}

int plant_event_indicators(const Plant *s, double z[N]) {
    double ddq[N], f[N];
    if (accelerations(s->q, s->dq, s->mode, s->tau, &s->p, ddq, f) != 0) return -1;
    for (int i = 0; i < N; i++)
        z[i] = s->mode[i] != 0 ? s->mode[i] * s->dq[i] : s->p.mu_c[i] - fabs(f[i]);
    return 0;
}

int plant_event_update(Plant *s) {
    int changed = 0;
    for (int i = 0; i < N; i++) {
        if (s->mode[i] != 0 && s->mode[i] * s->dq[i] <= 0.0 && s->dq[i] != 0.0) {
            s->dq[i] = 0.0;   /* a sliding joint reversed: it stops, then sticks or slides back */
            changed = 1;
        }
        s->tau_event[i] = s->tau[i];
    }
    if (settle(s->q, s->dq, s->tau, &s->p, s->mode, 1) != 0) return -1;
    return changed;
}

void plant_friction(const Plant *s, double tau_f[N]) {
    double ddq[N];
    if (accelerations(s->q, s->dq, s->mode, s->tau_event, &s->p, ddq, tau_f) != 0)
        for (int i = 0; i < N; i++) tau_f[i] = NAN;
}
