/* Van der Pol again, with nominal values 100 for its states: an importer
   that scales a scalar absolute tolerance by the nominals gives each state
   100 times the tolerance. */
#define NV 5
#define NX 2
#define NZ 0
enum { X, Y, DER_X, DER_Y, MU };
static const unsigned STATES[NX] = {X, Y};
static const unsigned DERS[NX] = {DER_X, DER_Y};
#define HAS_NOMINALS 1
static const double NOMINALS[NX] = {100.0, 100.0};

static void start_values(double *v) { v[X] = 2.0; v[Y] = 0.0; v[MU] = 1.0; }
static void calc(double t, double *v) {
    (void)t;
    v[DER_X] = v[Y];
    v[DER_Y] = v[MU] * (1.0 - v[X] * v[X]) * v[Y] - v[X];
}
static void indicators(double t, const double *v, double *z) { (void)t; (void)v; (void)z; }
static void event_update(double t, double *v, int *iteration, Event *e) { (void)t; (void)v; (void)iteration; (void)e; }
