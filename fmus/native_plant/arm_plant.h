/* The 2-DOF manipulator plant of Section 5 in plain C: model code only, no FMI.
 *
 * A faithful translation of fmus/shared/arm.py and fmus/shared/plant.py: the same formulas in
 * the same operation order, so that co-simulation results agree with the Python plant to the
 * last few bits.  Build with -ffp-contract=off (no fused multiply-add) to keep that promise.
 */
#ifndef ARM_PLANT_H
#define ARM_PLANT_H

#define N_JOINTS 2
#define MAX_EVENTS_PER_SUBSTEP 8
#define CROSSING_ITERATIONS 30

typedef struct {
    double m1, m2, l1, l2, J1, J2, g;           /* Table 1 */
    double eta_v[N_JOINTS], mu_c[N_JOINTS];     /* friction (31) */
    double q0[N_JOINTS], dq0[N_JOINTS];         /* initial state */
    int n_substeps;                             /* RK4 sub-steps per communication step */
} Params;

typedef struct {
    Params p;
    double tau[N_JOINTS];        /* input: applied joint torque */
    double q[N_JOINTS];          /* state: joint angle */
    double dq[N_JOINTS];         /* state: joint velocity */
    double tau_f[N_JOINTS];      /* co-simulation output: friction acting at the end of the last step */
    int mode[N_JOINTS];          /* model exchange: friction mode per joint, +1/-1 sliding, 0 stuck */
    double tau_event[N_JOINTS];  /* model exchange: the torque as sampled at the last event */
} Plant;

/* Default parameters of Section 5 (the Python plant's start values). */
void plant_defaults(Plant *s);

/* Problems with the parameters, as one message; returns 0 when they are usable. */
int plant_check(const Plant *s, char *message, int size);

/* q = q0, dq = dq0, tau_f = sliding friction of the initial velocity (as the Python plant). */
void plant_initialize(Plant *s);

/* Co-simulation: advance over one communication step of length h with tau held constant
 * (plant.step of fmus/shared/plant.py).  Returns 0, or -1 when the inertia matrix is singular. */
int plant_step(Plant *s, double h);

/* Model exchange.  Continuous states x = (q1, q2, dq1, dq2); the friction modes are discrete
 * states changed only at events.  Event indicator i is positive while joint i keeps its mode:
 * mode*dq for a sliding joint (zero at a velocity reversal), mu_c - |holding torque| for a stuck
 * joint (zero at break-away). */
int plant_derivatives(const Plant *s, double dx[2 * N_JOINTS]);
int plant_event_indicators(const Plant *s, double z[N_JOINTS]);
/* The event update: reversed sliding joints are stopped (dq = 0), the torque is sampled and the
 * modes are settled as at the start of a co-simulation sub-step.  Returns 1 if a state changed. */
int plant_event_update(Plant *s);
/* Friction acting with the current modes and the sampled torque (the model-exchange tau_f). */
void plant_friction(const Plant *s, double tau_f[N_JOINTS]);

#endif
