/* x' = 1 from x = 0; when x crosses 0.5 the FMU asks to end the run. */
#define NV 2
#define NX 1
#define NZ 1
enum { X, DER_X };
static const unsigned STATES[NX] = {X};
static const unsigned DERS[NX] = {DER_X};

static void start_values(double *v) { v[X] = 0.0; }
static void calc(double t, double *v) { (void)t; v[DER_X] = 1.0; }
static void indicators(double t, const double *v, double *z) { (void)t; z[0] = v[X] - 0.5; }
static void event_update(double t, double *v, int *iteration, Event *e) {
    (void)t; (void)iteration;
    if (v[X] >= 0.5) e->terminate = 1;
}
