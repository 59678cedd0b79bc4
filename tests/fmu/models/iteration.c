/* Event iteration: x' = 1; when x crosses 1 the discrete state d goes 0 -> 1,
   which asks for another iteration at the same instant, where d goes 1 -> 2. */
#define NV 3
#define NX 1
#define NZ 1
enum { X, DER_X, D };
static const unsigned STATES[NX] = {X};
static const unsigned DERS[NX] = {DER_X};

static void start_values(double *v) { v[X] = 0.0; v[D] = 0.0; }
static void calc(double t, double *v) { (void)t; v[DER_X] = 1.0; }
static void indicators(double t, const double *v, double *z) { (void)t; z[0] = v[X] - 1.0; }
static void event_update(double t, double *v, int *iteration, Event *e) {
    (void)t; (void)iteration;
    if (v[D] == 0.0 && v[X] >= 1.0) {
        v[D] = 1.0;
        e->new_needed = 1;
    } else if (v[D] == 1.0) {
        v[D] = 2.0;
    }
}
