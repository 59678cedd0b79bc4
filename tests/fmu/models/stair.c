/* A stair: no continuous state; the counter steps up by 1 at t = 1, 2, 3, ...
   (time events, announced one at a time, the first in the initial event
   iteration). */
#define NV 1
#define NX 0
#define NZ 0
enum { COUNTER };
static const unsigned STATES[1] = {0};
static const unsigned DERS[1] = {0};

static void start_values(double *v) { v[COUNTER] = 0.0; }
static void calc(double t, double *v) { (void)t; (void)v; }
static void indicators(double t, const double *v, double *z) { (void)t; (void)v; (void)z; }
static void event_update(double t, double *v, int *iteration, Event *e) {
    (void)iteration;
    /* At the initial event iteration (t = t0) nothing steps; at t = k the
       counter becomes k. */
    while (v[COUNTER] + 1.0 <= t * (1.0 + 1e-12)) v[COUNTER] += 1.0;
    e->next_defined = 1;
    e->next_time = v[COUNTER] + 1.0;
}
