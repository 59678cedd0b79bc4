/* SUNDIALS CVODE (BDF, dense direct solver, analytic Jacobian) on the four
 * shipped stiff models (models/stiff-*.json): the same equations, guards,
 * resets and timers, with CVODE's root finding (CVodeRootInit with a
 * direction per guard), CVodeReInit at every jump and CVodeSetStopTime for
 * time events. Prints one JSON line per model: the best of REPEAT wall
 * times, CVODE's counters and the event times.
 *
 *   sh peers/cvode/build.sh && ./target/stiff_cvode
 */
#include <cvode/cvode.h>
#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdio.h>
#include <string.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <time.h>

#define REPEAT 5
#define MAX_EVENTS 4096

typedef struct Model Model;
struct Model {
  const char *file;
  int n, nroots, mode0;
  double y0[3], t_end, rtol, atol;
  void (*flow)(int m, double t, const double *x, double *dy);
  void (*jac)(int m, double t, const double *x, double *J); /* row-major n*n */
  void (*guards)(int m, double t, const double *x, double *g);
  const int *direction;
  int (*jump)(int m, int i, double *x);
  /* Next time event of mode m entered at `entered` after `ticks` periods, or INFINITY. */
  double (*timer)(int m, double entered, long ticks);
  /* Applies it: the new mode; *self_loop tells whether periods keep counting. */
  int (*tick)(int m, double *x, int *self_loop);
};

typedef struct {
  const Model *model;
  int mode;
  long rhs;
} Data;

static int rhs_fn(sunrealtype t, N_Vector y, N_Vector dy, void *user) {
  Data *d = user;
  d->rhs++;
  d->model->flow(d->mode, t, N_VGetArrayPointer(y), N_VGetArrayPointer(dy));
  return 0;
}

static int jac_fn(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *user, N_Vector t1, N_Vector t2, N_Vector t3) {
  Data *d = user;
  int n = d->model->n;
  double buf[9] = {0};
  d->model->jac(d->mode, t, N_VGetArrayPointer(y), buf);
  for (int i = 0; i < n; i++)
    for (int j = 0; j < n; j++) SM_ELEMENT_D(J, i, j) = buf[i * n + j];
  return 0;
}

static int root_fn(sunrealtype t, N_Vector y, sunrealtype *g, void *user) {
  Data *d = user;
  d->model->guards(d->mode, t, N_VGetArrayPointer(y), g);
  return 0;
}

/* ---------------------------------------------------------------- models */

static const double MU = 1000.0;
static void vdp_flow(int m, double t, const double *x, double *dy) {
  dy[0] = x[1];
  dy[1] = MU * (1 - x[0] * x[0]) * x[1] - x[0];
}
static void vdp_jac(int m, double t, const double *x, double *J) {
  J[0] = 0; J[1] = 1;
  J[2] = -2 * MU * x[0] * x[1] - 1; J[3] = MU * (1 - x[0] * x[0]);
}
static void vdp_guards(int m, double t, const double *x, double *g) {
  g[0] = m == 0 ? x[0] : 1.0;  /* to_left, falling */
  g[1] = m == 1 ? x[0] : -1.0; /* to_right, rising */
}
static const int vdp_dir[] = {-1, 1};
static int vdp_jump(int m, int i, double *x) { return 1 - m; }
static double no_timer(int m, double entered, long ticks) { return INFINITY; }
static int no_tick(int m, double *x, int *self_loop) { *self_loop = 0; return m; }

static const double VIN = 12, L = 20e-6, C = 100e-6, R = 10, RON = 1e-5, ROFF = 1e5, PER = 1e-4, DUTY = 0.4;
static void buck_res(int m, double *rs, double *rd) {
  *rs = m == 0 ? RON : ROFF;
  *rd = m == 1 ? RON : ROFF;
}
static void buck_flow(int m, double t, const double *x, double *dy) {
  double rs, rd;
  buck_res(m, &rs, &rd);
  double va = (VIN / rs - x[0]) / (1 / rs + 1 / rd);
  dy[0] = (va - x[1]) / L;
  dy[1] = (x[0] - x[1] / R) / C;
  dy[2] = 1;
}
static void buck_jac(int m, double t, const double *x, double *J) {
  double rs, rd;
  buck_res(m, &rs, &rd);
  double k = 1 / (1 / rs + 1 / rd);
  memset(J, 0, 9 * sizeof(double));
  J[0] = -k / L; J[1] = -1 / L;
  J[3] = 1 / C;  J[4] = -1 / (R * C);
}
static void buck_guards(int m, double t, const double *x, double *g) {
  g[0] = m == 0 ? x[2] - DUTY * PER : -1.0; /* switch_off, rising */
  g[1] = m == 1 ? x[0] : 1.0;               /* diode_off, falling */
  g[2] = m != 0 ? x[2] - PER : -1.0;        /* switch_on, rising */
}
static const int buck_dir[] = {1, -1, 1};
static int buck_jump(int m, int i, double *x) {
  if (i == 0) return 1;
  if (i == 1) return 2;
  x[2] = 0;
  return 0;
}

static void rob_flow(int m, double t, const double *x, double *dy) {
  double a = x[0], b = x[1], c = x[2];
  dy[0] = -0.04 * a + 1e4 * b * c;
  dy[1] = 0.04 * a - 1e4 * b * c - 3e7 * b * b;
  dy[2] = 3e7 * b * b;
}
static void rob_jac(int m, double t, const double *x, double *J) {
  double b = x[1], c = x[2];
  J[0] = -0.04; J[1] = 1e4 * c; J[2] = 1e4 * b;
  J[3] = 0.04;  J[4] = -1e4 * c - 6e7 * b; J[5] = -1e4 * b;
  J[6] = 0;     J[7] = 6e7 * b; J[8] = 0;
}
static void rob_guards(int m, double t, const double *x, double *g) { g[0] = m == 0 ? x[2] - 0.9 : -1.0; }
static const int rob_dir[] = {1};
static int rob_jump(int m, int i, double *x) { return 1; }
static double rob_timer(int m, double entered, long ticks) { return m == 0 ? entered + (ticks + 1) * 20.0 : INFINITY; }
static int rob_tick(int m, double *x, int *self_loop) { x[0] += 0.2; *self_loop = 1; return m; }

static const double G = 9.81, K = 1e7, DAMP = 1e5;
static void ball_flow(int m, double t, const double *x, double *dy) {
  dy[0] = x[1];
  dy[1] = m == 0 ? -G : -G - K * x[0] - DAMP * x[1];
}
static void ball_jac(int m, double t, const double *x, double *J) {
  J[0] = 0; J[1] = 1;
  J[2] = m == 0 ? 0 : -K; J[3] = m == 0 ? 0 : -DAMP;
}
static void ball_guards(int m, double t, const double *x, double *g) {
  g[0] = m == 0 ? x[0] : 1.0;                       /* impact, falling */
  g[1] = m == 1 ? -K * x[0] - DAMP * x[1] : 1.0;    /* lift_off, falling */
}
static const int ball_dir[] = {-1, -1};
static int ball_jump(int m, int i, double *x) { return 1 - m; }
static double ball_timer(int m, double entered, long ticks) { return m == 1 ? entered + 0.5 : INFINITY; }
static int ball_tick(int m, double *x, int *self_loop) { x[1] = 4.0; *self_loop = 0; return 0; }

static const Model MODELS[] = {
    {"stiff-vanderpol-relay.json", 2, 2, 0, {2, 0, 0}, 3000, 1e-6, 1e-8, vdp_flow, vdp_jac, vdp_guards, vdp_dir, vdp_jump, no_timer, no_tick},
    {"stiff-buck-converter.json", 3, 3, 0, {0, 0, 0}, 0.02, 1e-6, 1e-9, buck_flow, buck_jac, buck_guards, buck_dir, buck_jump, no_timer, no_tick},
    {"stiff-robertson-dosing.json", 3, 1, 0, {1, 0, 0}, 400, 1e-6, 1e-10, rob_flow, rob_jac, rob_guards, rob_dir, rob_jump, rob_timer, rob_tick},
    {"stiff-ball-floor.json", 2, 2, 0, {1, 0, 0}, 10, 1e-6, 1e-9, ball_flow, ball_jac, ball_guards, ball_dir, ball_jump, ball_timer, ball_tick},
};

typedef struct {
  double wall, events[MAX_EVENTS];
  long rhs, steps, setups, jacs, nevents;
  int ok;
} Result;

/* CVodeReInit zeroes CVODE's counters: add them up before each one. */
static void add_counters(void *mem, Result *res) {
  long nsteps, nsetups, nje;
  CVodeGetNumSteps(mem, &nsteps);
  CVodeGetNumLinSolvSetups(mem, &nsetups);
  CVodeGetNumJacEvals(mem, &nje);
  res->steps += nsteps;
  res->setups += nsetups;
  res->jacs += nje;
}

static void run(const Model *mo, SUNContext ctx, Result *res) {
  Data d = {mo, mo->mode0, 0};
  N_Vector y = N_VNew_Serial(mo->n, ctx);
  double *x = N_VGetArrayPointer(y);
  for (int i = 0; i < mo->n; i++) x[i] = mo->y0[i];
  void *mem = CVodeCreate(CV_BDF, ctx);
  CVodeInit(mem, rhs_fn, 0.0, y);
  CVodeSStolerances(mem, mo->rtol, mo->atol);
  CVodeSetUserData(mem, &d);
  SUNMatrix A = SUNDenseMatrix(mo->n, mo->n, ctx);
  SUNLinearSolver LS = SUNLinSol_Dense(y, A, ctx);
  CVodeSetLinearSolver(mem, LS, A);
  CVodeSetJacFn(mem, jac_fn);
  CVodeSetMaxNumSteps(mem, 1000000);
  CVodeRootInit(mem, mo->nroots, root_fn);
  CVodeSetRootDirection(mem, (int *)mo->direction);
  double t = 0, entered = 0;
  long ticks = 0;
  int found[8];
  res->nevents = 0;
  res->steps = res->setups = res->jacs = 0;
  res->ok = 1;
  while (t < mo->t_end) {
    double te = mo->timer(d.mode, entered, ticks);
    double stop = te < mo->t_end ? te : mo->t_end;
    CVodeSetStopTime(mem, stop);
    int flag = CVode(mem, stop, y, &t, CV_NORMAL);
    if (flag < 0) { res->ok = 0; break; }
    int jumped = 0;
    if (flag == CV_ROOT_RETURN) {
      CVodeGetRootInfo(mem, found);
      for (int i = 0; i < mo->nroots; i++)
        if (found[i]) { d.mode = mo->jump(d.mode, i, x); jumped = 1; break; }
      entered = t;
      ticks = 0;
    } else if (t == te) {
      int self_loop;
      d.mode = mo->tick(d.mode, x, &self_loop);
      if (self_loop) ticks++; else { entered = t; ticks = 0; }
      jumped = 1;
    }
    if (jumped) {
      if (res->nevents < MAX_EVENTS) res->events[res->nevents] = t;
      res->nevents++;
      add_counters(mem, res);
      CVodeReInit(mem, t, y);
    }
  }
  add_counters(mem, res);
  res->rhs = d.rhs;
  CVodeFree(&mem);
  SUNLinSolFree(LS);
  SUNMatDestroy(A);
  N_VDestroy(y);
}

int main(void) {
  SUNContext ctx;
  SUNContext_Create(NULL, &ctx);
  static Result res;
  for (size_t k = 0; k < sizeof MODELS / sizeof MODELS[0]; k++) {
    double best = INFINITY;
    for (int r = 0; r < REPEAT; r++) {
      struct timespec a, b;
      clock_gettime(CLOCK_MONOTONIC, &a);
      run(&MODELS[k], ctx, &res);
      clock_gettime(CLOCK_MONOTONIC, &b);
      double w = (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec);
      if (w < best) best = w;
    }
    printf("{\"file\": \"%s\", \"ok\": %s, \"wall_s\": %.9g, \"rhs\": %ld, \"steps\": %ld, \"setups\": %ld, \"jacs\": %ld, \"events\": [",
           MODELS[k].file, res.ok ? "true" : "false", best, res.rhs, res.steps, res.setups, res.jacs);
    for (long e = 0; e < res.nevents && e < MAX_EVENTS; e++) printf("%s%.17g", e ? ", " : "", res.events[e]);
    printf("]}\n");
  }
  SUNContext_Free(&ctx);
  return 0;
}
