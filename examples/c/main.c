/* Closed-loop simulation of the mobile manipulator in plain C, without Python.
 *
 * The workspace controller of Proposition 3 with the dynamically consistent pull-back
 * (symse3.control.pullback_dynamic) drives the Puma 560 on the Nomad XR4000 base; the robot is
 * simulated by its forward dynamics (articulated-body algorithm) with RK4 and the torque held
 * over each 1 ms step. Both live in ONE generated function, the simulator step
 *
 *     mobile_manipulator_sim_workspace_dynamic_inertia_diagonal_zoh(x, ref, p) -> (x_next, y)
 *
 * written by `symse3 codegen` (symse3/codegen_robot.py) together with the controllers, the
 * dynamics and the helpers used here. The reference is the screw motion
 * g_r(t) = fk(q_nominal) exp(t XI) (constant body twist XI, zero twist derivative); the robot
 * starts away from it (arm joints offset by Q_ERROR, at rest) and the base actuators lag with a
 * 50 ms time constant. The robot's limits are on, as in symse3.sim.simulate: the controller
 * clips its torque to the effort limits, keeps the joints off their limits through the null
 * space and damps its pseudoinverse near singularities; the simulated robot has hard stops and
 * saturating actuators (the defaults of the generated mobile_manipulator_sim_limits). Prints the
 * time per step and the final state with 17 digits (tests/test_examples_c.py compares it with the
 * same loop simulated from Python).
 *
 * Usage: closed_loop [steps]      (default 10000 steps of 1 ms; a positive integer)
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mobile_manipulator_symse3.h"

#define N 9                      /* joints: base x, y, yaw, Puma joints 1-6 */
#define NX (4 * N)               /* state: q, dq, actuator (lag) torques, odometry drift */
#define NREF (28 + 3 * N)        /* reference: g_r (4x4), X_r, dX_r, q_r, dq_r, ddq_r */
#define NY (3 * N + 12)          /* step outputs: tau_cmd, tau_applied, f_ff, f_pd, tau_unclipped */
#define NP (54 + 15 * N + 4)     /* parameters: K1, K2, KD, 15 per-joint vectors, dt, 3 scalars */

#define STEP mobile_manipulator_sim_workspace_dynamic_inertia_diagonal_zoh

static const double DT = 1e-3;
static const double BASE_LAG = 0.05; /* s, first-order lag of the base actuators */
static const double Q_NOMINAL[N] = {0.0, 0.0, 0.0, 0.0, 0.6, -3.0, 0.3, 1.0, 0.2};
static const double Q_ERROR[N] = {0.0, 0.0, 0.0, 0.05, -0.1, 0.1, 0.15, -0.15, 0.15};
static const double XI[6] = {0.0, 0.0, 0.1, 0.05, 0.0, 0.02}; /* (omega, v) */

/* Call a generated function with static work arrays (the _SZ_ macros of the header). */
#define CALL(f, arg, res) CALL_(f, arg, res) /* expands f (e.g. STEP) before pasting */
#define CALL_(f, arg, res)                                                        \
  do {                                                                            \
    static casadi_int iw_[f##_SZ_IW + 1];                                         \
    static casadi_real w_[f##_SZ_W + 1];                                          \
    if (f(arg, res, iw_, w_, 0)) {                                                \
      fprintf(stderr, "%s failed\n", #f);                                         \
      exit(1);                                                                    \
    }                                                                             \
  } while (0)

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* c = a b for 4x4 column-major matrices */
static void mul4(const double* a, const double* b, double* c) {
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 4; ++i) {
      double s = 0.0;
      for (int k = 0; k < 4; ++k) s += a[i + 4 * k] * b[k + 4 * j];
      c[i + 4 * j] = s;
    }
}

/* rotation angle and translation distance between two poses (column-major 4x4) */
static void pose_error(const double* g, const double* gr, double* angle, double* dist) {
  double tr = 0.0, d2 = 0.0;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) tr += gr[k + 4 * i] * g[k + 4 * i]; /* tr(Rr^T R) */
  for (int k = 0; k < 3; ++k) d2 += (g[k + 12] - gr[k + 12]) * (g[k + 12] - gr[k + 12]);
  double c = 0.5 * (tr - 1.0);
  *angle = acos(c > 1.0 ? 1.0 : (c < -1.0 ? -1.0 : c));
  *dist = sqrt(d2);
}

static void end_effector(const double* q, double* g) {
  const double* arg[1] = {q};
  double* res[1] = {g};
  CALL(mobile_manipulator_fk, arg, res);
}

/* the reference column at time t: g_r = g0 exp(t XI), X_r = XI, dX_r = 0, no joint part */
static void reference(const double* g0, double t, double* ref) {
  double txi[6], e[16], gr[16], zero6[6] = {0}, zeroN[N] = {0};
  for (int i = 0; i < 6; ++i) txi[i] = t * XI[i];
  const double* a_exp[1] = {txi};
  double* r_exp[1] = {e};
  CALL(se3_exp, a_exp, r_exp);
  mul4(g0, e, gr);
  const double* arg[6] = {gr, XI, zero6, zeroN, zeroN, zeroN};
  double* res[1] = {ref};
  CALL(mobile_manipulator_sim_reference, arg, res);
}

/* the step count: a whole positive decimal number, nothing else ("1e3", "10x", "-5" are refused) */
static long parse_steps(const char* text) {
  char* end = NULL;
  errno = 0;
  long steps = strtol(text, &end, 10);
  if (errno != 0 || end == text || *end != '\0' || steps < 1) return -1;
  return steps;
}

int main(int argc, char** argv) {
  long steps = 10000;
  if (argc > 2 || (argc == 2 && (steps = parse_steps(argv[1])) < 0)) {
    fprintf(stderr, "usage: %s [steps]   (steps: a positive integer, default 10000; got '%s')\n",
            argv[0], argc > 1 ? argv[1] : "");
    return 2;
  }
  /* parameters: gains of Prop. 3, weights, null space, (unused) joint gains, disturbances */
  double K1[9] = {0}, K2[9] = {0}, KD[36] = {0};
  for (int i = 0; i < 3; ++i) K1[4 * i] = K2[4 * i] = 16.0;
  for (int i = 0; i < 6; ++i) KD[7 * i] = 8.0;
  double w[N], k_null[N], d_null[N], zero[N] = {0}, lag[N] = {0};
  for (int i = 0; i < N; ++i) {
    w[i] = 1.0;                     /* W = diag(M(q)) */
    k_null[i] = i < 2 ? 0.0 : 1.0;  /* posture, not on the base translation */
    d_null[i] = 2.0;                /* self-motion damping */
  }
  for (int i = 0; i < 3; ++i) lag[i] = BASE_LAG;
  /* the limit handling and the plant's limits: the defaults, stops tuned at Q_NOMINAL */
  double tau_max[N], k_limit[N], margin[N], sr_damping, sr_mu0, sr_length, effort[N], stop_k[N],
      stop_d[N];
  {
    const double* arg[1] = {Q_NOMINAL};
    double* res[9] = {tau_max, k_limit, margin, &sr_damping, &sr_mu0, &sr_length, effort, stop_k,
                      stop_d};
    CALL(mobile_manipulator_sim_limits, arg, res);
  }
  double p[NP];
  {
    const double* arg[22] = {K1, K2, KD, w, k_null, d_null, Q_NOMINAL, zero, zero,
                             lag, zero, zero, &DT, tau_max, k_limit, margin, &sr_damping,
                             &sr_mu0, &sr_length, effort, stop_k, stop_d};
    double* res[1] = {p};
    CALL(mobile_manipulator_sim_parameters, arg, res);
  }
  /* initial state: arm joints offset from the nominal configuration, at rest */
  double x[NX] = {0}, x_next[NX], y[NY], ref[NREF], g0[16], g[16];
  end_effector(Q_NOMINAL, g0);
  for (int i = 0; i < N; ++i) x[i] = Q_NOMINAL[i] + Q_ERROR[i];

  double angle0, dist0;
  reference(g0, 0.0, ref);
  end_effector(x, g);
  pose_error(g, ref, &angle0, &dist0);

  double t0 = now();
  for (long k = 0; k < steps; ++k) {
    reference(g0, k * DT, ref);
    const double* arg[3] = {x, ref, p};
    double* res[2] = {x_next, y};
    CALL(STEP, arg, res);
    memcpy(x, x_next, sizeof x);
  }
  double elapsed = now() - t0;

  double angle, dist;
  reference(g0, steps * DT, ref);
  end_effector(x, g);
  pose_error(g, ref, &angle, &dist);
  printf("controller workspace-dynamic (%s)\n", "mobile_manipulator_sim_workspace_dynamic_"
         "inertia_diagonal_zoh");
  printf("steps %ld dt %g simulated %g s\n", steps, DT, steps * DT);
  printf("time_per_step_us %.3f\n", 1e6 * elapsed / steps);
  printf("real_time_factor %.1f\n", steps * DT / elapsed);
  printf("pose_error_initial %.6g rad %.6g m\n", angle0, dist0);
  printf("pose_error_final %.6g rad %.6g m\n", angle, dist);
  printf("state");
  for (int i = 0; i < NX; ++i) printf(" %.17g", x[i]);
  printf("\n");
  return 0;
}
