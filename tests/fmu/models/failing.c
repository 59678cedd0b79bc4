/* x' = 1 from x = 0; GetDerivatives answers Error from t = 0.5 on (an FMU
   whose model breaks down mid-run). */
#define NV 2
#define NX 1
#define NZ 0
enum { X, DER_X };
static const unsigned STATES[NX] = {X};
static const unsigned DERS[NX] = {DER_X};
#define FAILS_FROM 0.5

static void start_values(double *v) { v[X] = 0.0; }
static void calc(double t, double *v) { (void)t; v[DER_X] = 1.0; }
static void indicators(double t, const double *v, double *z) { (void)t; (void)v; (void)z; }
static void event_update(double t, double *v, int *iteration, Event *e) { (void)t; (void)v; (void)iteration; (void)e; }
