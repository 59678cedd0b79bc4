/* Van der Pol: x' = y, y' = mu (1 - x^2) y - x. No events. */
#define NV 5
#define NX 2
#define NZ 0
enum { X, Y, DER_X, DER_Y, MU };
static const unsigned STATES[NX] = {X, Y};
static const unsigned DERS[NX] = {DER_X, DER_Y};

static void start_values(double *v) { v[X] = 2.0; v[Y] = 0.0; v[MU] = 1.0; }
static void calc(double t, double *v) {
    (void)t;
    v[DER_X] = v[Y];
    v[DER_Y] = v[MU] * (1.0 - v[X] * v[X]) * v[Y] - v[X];
}
static void indicators(double t, const double *v, double *z) { (void)t; (void)v; (void)z; }
static void event_update(double t, double *v, int *iteration, Event *e) { (void)t; (void)v; (void)iteration; (void)e; }

/* d(der x, der y) / d(x, y) applied to a seed: the directional derivative. */
#define HAS_JACOBIAN 1
static double jacobian_entry(const double *v, unsigned row_vr, unsigned col_vr) {
    double j[2][2] = {{0.0, 1.0}, {-2.0 * v[MU] * v[X] * v[Y] - 1.0, v[MU] * (1.0 - v[X] * v[X])}};
    int r = row_vr == DER_X ? 0 : row_vr == DER_Y ? 1 : -1;
    int c = col_vr == X ? 0 : col_vr == Y ? 1 : -1;
    return (r < 0 || c < 0) ? 0.0 : j[r][c];
}
