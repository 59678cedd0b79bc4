/* A bouncing ball: h' = v, v' = -g; at h = 0 falling, v := -e v. */
#define NV 6
#define NX 2
#define NZ 1
enum { H, V, DER_H, DER_V, G, E };
static const unsigned STATES[NX] = {H, V};
static const unsigned DERS[NX] = {DER_H, DER_V};

static void start_values(double *v) {
    v[H] = 1.0; v[V] = 0.0; v[G] = 9.81; v[E] = 0.7;
}
static void calc(double t, double *v) {
    (void)t;
    v[DER_H] = v[V];
    v[DER_V] = -v[G];
}
static void indicators(double t, const double *v, double *z) {
    (void)t;
    z[0] = v[H];
}
static void event_update(double t, double *v, int *iteration, Event *e) {
    (void)t; (void)iteration;
    if (v[H] <= 0.0 && v[V] < 0.0) {
        v[V] = -v[E] * v[V];
        e->values_changed = 1;
    }
}
