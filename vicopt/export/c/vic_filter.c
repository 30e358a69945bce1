/*
 * vic_filter.c -- online passivity filters (paper (19), (36), smooth V4), C99. See vic_filter.h.
 *
 * Every expression below is written in the order of the Python source it mirrors (named in each
 * comment), because floating-point operations are not associative: (a * b) * c in Python is
 * (a * b) * c here. Compile with -ffp-contract=off (gcc's default for ISO C modes such as
 * -std=c99 is already "off"; for -std=gnu99 it is "fast", which may fuse a * b + c into one
 * rounding on machines with FMA) and never with -ffast-math.
 */
#include "vic_filter.h"

#include <math.h>

/* gcc ignores this pragma (use -ffp-contract=off); clang and other C99 compilers honour it. */
#if !defined(__GNUC__) || defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* Python's sys.float_info.epsilon (vicopt/filters/smooth.py _EPS). */
#define VIC_EPS 2.220446049250313e-16

/* ------------------------------------------------------------------ segment (segment.py) */
static void vic_segment_set(vic_segment *s, double k0, double d0, double k1, double d1,
                            double m, double alpha)
{
    double dk, dd, two_m, den;
    s->k0 = k0; s->d0 = d0; s->k1 = k1; s->d1 = d1;
    dk = s->dk = k1 - k0;
    dd = s->dd = d1 - d0;
    s->moving = (dk != 0.0 || dd != 0.0);
    two_m = 2.0 / m;
    s->a1 = dd;
    s->a2 = dk + two_m * d0 * dd;
    s->a3 = two_m * dd * dd;
    s->a4 = two_m * (d0 * dk + k0 * dd);
    s->a5 = two_m * dk * dd;
    s->a6 = two_m * k0 * d0;
    den = s->v2den = alpha * dd + dk;
    s->v2a = den > 0 ? 2.0 * alpha * dk / den : INFINITY;
    s->v2b = den > 0 ? 2.0 * alpha * k0 / den : INFINITY;
}

/* (33): gammadot bound from (29), k - ddot >= 0 [1/s]; inf when dd <= 0. */
static double vic_h2(const vic_segment *s, double g)
{
    double dd = s->dd;
    return dd > 0 ? (s->k0 + g * s->dk) / dd : INFINITY;
}

/* (35): gammadot bound from (30) without its gammaddot term [1/s]; inf if a2 + a3 g <= 0. */
static double vic_h3(const vic_segment *s, double g)
{
    double den = s->a2 + s->a3 * g;
    return den > 0 ? (s->a4 * g + s->a5 * g * g + s->a6) / den : INFINITY;
}

/* (18): a gamma + b [1/s]; inf when alpha dd + dk <= 0. */
static double vic_v2_bound(const vic_segment *s, double g)
{
    return s->v2den > 0 ? s->v2a * g + s->v2b : INFINITY;
}

/* ------------------------------------------------------------------ paper filters (paper.py) */
/* _rate(): gammadot [1/s] of (19) or (36) at gamma = g with target gammabar = 1. */
static double vic_rate(int law, const vic_segment *s, double g, double beta)
{
    double r = beta * (1.0 - g);
    double h;
    if (law == VIC_LAW_V4) {
        h = vic_h2(s, g);
        if (h < r) r = h;
        h = vic_h3(s, g);
        if (h < r) r = h;
    } else {
        h = vic_v2_bound(s, g);
        if (h < r) r = h;
    }
    return r;
}

static double vic_clip01(double g) { return g < 0.0 ? 0.0 : (g > 1.0 ? 1.0 : g); }

/* MultiLevelFilter.step() */
static void vic_paper_step(vic_filter *f, double k_des, double d_des, double *k_out, double *d_out)
{
    vic_segment *s = &f->seg;
    double g = f->gamma;
    double k = s->k0 + g * s->dk;
    double d = s->d0 + g * s->dd;
    if (k_des != s->k1 || d_des != s->d1) {
        vic_segment_set(s, k, d, k_des, d_des, f->m, f->alpha);
        g = 0.0;
    }
    if (s->moving) {
        double g_new = vic_clip01(g + f->dt * vic_rate(f->law, s, g, f->beta));
        if (f->law == VIC_LAW_V2) {
            /* guard: (13) on the checker's central differences, r[n] <= 4 alpha k[n] - r[n-1] */
            double comb = s->v2den, cap = 4.0 * f->alpha * k - f->r_prev;
            if (comb > 0.0 && (g_new - g) * comb > cap * f->dt) {
                g_new = g + (cap > 0.0 ? cap : 0.0) * f->dt / comb * (1.0 - 1e-12);
                f->guarded += 1;
            }
            f->r_prev = (g_new - g) * comb / f->dt;
        }
        g = g_new;
    } else if (f->law == VIC_LAW_V2) {
        f->r_prev = 0.0;
    }
    f->gamma = g;
    f->n += 1;
    *k_out = k;
    *d_out = d;
}

/* ------------------------------------------------------------------ smooth V4 (smooth.py) */
/* Constants of vicopt/sampled.py: HELD_MARGIN, HELD_RISE_FACTOR, HELD_OMEGA_FACTOR,
 * HELD_RISE_CAP, HELD_EPS_LIMIT. */
#define VIC_HELD_MARGIN 1e-3
#define VIC_HELD_RISE_FACTOR 2.0
#define VIC_HELD_OMEGA_FACTOR 2.0
#define VIC_HELD_RISE_CAP 0.01
#define VIC_HELD_EPS_LIMIT 0.5

/* vicopt.sampled.held_bounds() via SmoothV4Filter._held_bounds(). */
static void vic_smooth_held_bounds(vic_filter *f)
{
    double w, floor_, cap, m = f->m, dt = f->dt;
    w = sqrt((f->k_max > 0.0 ? f->k_max : 0.0) / m);
    floor_ = VIC_HELD_OMEGA_FACTOR * w * w * dt * dt;
    cap = 0.5 * dt * (w + (f->d_max > 0.0 ? f->d_max : 0.0) / m);
    if (VIC_HELD_RISE_CAP < cap) cap = VIC_HELD_RISE_CAP;
    f->held = 1;
    if (VIC_HELD_RISE_FACTOR * cap + floor_ > VIC_HELD_EPS_LIMIT) {
        cap = (VIC_HELD_EPS_LIMIT - floor_) / VIC_HELD_RISE_FACTOR;
        if (cap <= 0.0) {
            f->held = 0;
            f->rise_cap = INFINITY;
            f->eps_max = 0.0;
            return;
        }
    }
    f->rise_cap = cap;
    f->eps_max = VIC_HELD_RISE_FACTOR * cap + floor_;
}

/* SmoothV4Filter._set_target(): new target and the rounding margin kept on (30) [N/(m s)]. */
static void vic_smooth_set_target(vic_filter *f, double k1, double d1)
{
    double kmax, dmax, dt = f->dt, m = f->m;
    f->k1 = k1;
    f->d1 = d1;
    if (k1 > f->k_max || d1 > f->d_max) {
        f->k_max = k1 > f->k_max ? k1 : f->k_max;
        f->d_max = d1 > f->d_max ? d1 : f->d_max;
        vic_smooth_held_bounds(f);
    }
    kmax = fabs(k1) > fabs(f->k) ? fabs(k1) : fabs(f->k);
    dmax = fabs(d1) > fabs(f->d) ? fabs(d1) : fabs(f->d);
    f->tol = 256.0 * VIC_EPS * (4.0 * dmax / (dt * dt) + 2.0 * kmax / dt + 2.0 * dmax * kmax / m
                                + 2.0 * dmax * dmax / (m * dt));
}

/* SmoothV4Filter._u_brake(): largest rate [1/s, in units of the line from (k, d) to the target]
 * from which (31)-limited braking stops at the target (ed > 0). */
static double vic_u_brake(const vic_filter *f, double k, double d, double ek, double ed)
{
    double tm = 2.0 / f->m;
    double a2 = ek + tm * d * ed, a3 = tm * ed * ed;
    double a4 = tm * (d * ek + k * ed), a5 = tm * ek * ed, a6 = tm * k * d;
    if (a2 > 0.0) {
        double h3 = a6 / a2, den, x, tau;
        den = a2 + 0.5 * a3;
        if (den > 0.0) {
            x = (0.5 * a4 + 0.25 * a5 + a6) / den;
            if (x < h3) h3 = x;
        }
        den = a2 + a3;
        if (den > 0.0) {
            x = (a4 + a5 + a6) / den;
            if (x < h3) h3 = x;
        }
        tau = 1.1 * ed / a2 + f->dt;
        return (sqrt(1.0 + 2.0 * tau * h3) - 1.0) / tau;
    }
    /* a2 <= 0: the braking deceleration is at least a6 / a1 */
    return sqrt(2.0 * a6 / ed) / 1.1;
}

/* SmoothV4Filter._held_w_lo(): smallest damping rate for (27) of the held storage over the
 * period before [N/m]. */
static double vic_held_w_lo(const vic_filter *f, double k, double d, double v_p, double w_p)
{
    double dt = f->dt, m = f->m, d0, k0, s, a0, beta, c_w;
    d0 = d - dt * w_p;
    k0 = k - dt * v_p;
    s = (d0 + d) * k0 / m;
    a0 = s - (d * d - d0 * d0) / (m * dt) + (d * k - d0 * k0) / m - w_p * (1.0 - 0.5 * dt * d0 / m) / dt;
    beta = v_p > 0.0 ? 1.0 - f->eps_max : 1.0;
    c_w = (1.0 - 0.5 * dt * d / m) / dt;
    return (VIC_HELD_MARGIN * s + v_p / beta - a0) / c_w + f->tol / c_w;
}

/* SmoothV4Filter.step() */
static void vic_smooth_step(vic_filter *f, double k_des, double d_des, double *k_out, double *d_out)
{
    double k = f->k, d = f->d, v_p = f->kdot, w_p = f->ddot;
    double ek, ed, dt, m, u, ub, v, w, w_hi, c_d, c0, a_line, s, w_lo, w_top;
    *k_out = k;
    *d_out = d;
    f->n += 1;
    if (k_des != f->k1 || d_des != f->d1)
        vic_smooth_set_target(f, k_des, d_des);
    ek = f->k1 - k;
    ed = f->d1 - d;
    if (ek == 0.0 && ed == 0.0 && v_p == 0.0 && w_p == 0.0)
        return;
    dt = f->dt;
    m = f->m;
    /* 2. desired rate along the line to the target */
    u = f->beta;
    if (ed > 0.0) {
        ub = vic_u_brake(f, k, d, ek, ed);
        if (ub < u) u = ub;
        ub = 0.99 * (f->k1 < k ? f->k1 : k) / ed;
        if (ub < u) u = ub;
    }
    v = u * ek;
    w = u * ed;
    /* 3. exact (29) and (30) at sample n */
    w_hi = (2.0 * k - w_p) * (1.0 - 1e-12);
    if (w > w_hi) {
        if (w_hi > 0.0) {
            v = v * w_hi / w;
            w = w_hi;
        } else {
            v = 0.0;
            w = w_hi;
        }
    }
    c_d = 1.0 / dt - d / m;
    c0 = (2.0 / m) * d * k - (d / m) * w_p - 0.5 * v_p - w_p / dt - f->tol;
    if (c_d * w - 0.5 * v + c0 < 0.0) {
        a_line = c_d * ed - 0.5 * ek;
        if (a_line < 0.0 && u > 0.0) {
            /* slowing along the line helps: largest admissible fraction of the line rate */
            s = c0 / (-a_line * u);
            s = s < 0.0 ? 0.0 : s;
            v = v * s;
            w = w * s;
            if (c_d * w - 0.5 * v + c0 < 0.0)
                w = (0.5 * v - c0) / c_d;
        } else if (c_d > 0.0) {
            w = (0.5 * v - c0) / c_d;  /* damping rate raised to the (30) limit */
        }
        if (w > w_hi) {
            w = w_hi;
            v = 2.0 * (c_d * w + c0);  /* stiffness rate lowered until (30) holds */
        }
        if (c_d * w - 0.5 * v + c0 < -1e-9 * fabs(c0) || w > 2.0 * k - w_p)
            f->conflicts += 1;
    }
    /* 4. the held V3 storage (docs/sampled.md) */
    w_lo = f->held ? vic_held_w_lo(f, k, d, v_p, w_p) : -INFINITY;
    w_top = w_hi;
    if (d > 0.0 && f->held) {
        double a = k * (1.0 - dt * d / m) * (1.0 - 2.0 * VIC_HELD_MARGIN);
        double b = 2.0 * f->rise_cap * d / ((1.0 - f->rise_cap) * dt);
        double t = (b < a ? b : a) * (1.0 - 1e-12);
        if (t < w_top) w_top = t;
    }
    if (w < w_lo)
        w = w_lo;
    if (w > w_top) {
        w = w_top;
        if (w < w_lo)
            f->conflicts += 1;
        if (c_d * w - 0.5 * v + c0 < 0.0)
            v = 2.0 * (c_d * w + c0);  /* stiffness rate lowered until (30) holds */
    }
    if (k + dt * v < 0.0)
        v = -k / dt;
    if (d + dt * w < 0.0)
        w = -d / dt;
    f->k = k + dt * v;
    f->d = d + dt * w;
    f->kdot = v;
    f->ddot = w;
}

/* ------------------------------------------------------------------ public API */
int vic_filter_init(vic_filter *f, int law, double mass, double beta, double dt,
                    double k_init, double d_init, double alpha)
{
    if (f == 0)
        return -1;
    if (law != VIC_LAW_V2 && law != VIC_LAW_V4 && law != VIC_LAW_V4_SMOOTH)
        return -1;
    if (!(isfinite(mass) && mass > 0.0) || !(isfinite(dt) && dt > 0.0)
        || !(isfinite(beta) && beta > 0.0))
        return -1;
    if (!(isfinite(k_init) && k_init >= 0.0) || !(isfinite(d_init) && d_init >= 0.0)
        || !(isfinite(alpha) && alpha >= 0.0))
        return -1;
    f->law = law;
    f->m = mass;
    f->beta = beta;
    f->dt = dt;
    f->alpha = law == VIC_LAW_V2 ? alpha : 0.0;
    vic_segment_set(&f->seg, k_init, d_init, k_init, d_init, mass, f->alpha);
    f->gamma = 0.0;
    f->k = k_init;
    f->d = d_init;
    f->k1 = k_init;
    f->d1 = d_init;
    f->kdot = 0.0;
    f->ddot = 0.0;
    f->tol = 0.0;
    f->r_prev = 0.0;
    f->guarded = 0;
    f->n = 0;
    f->conflicts = 0;
    f->k_max = k_init;
    f->d_max = d_init;
    vic_smooth_held_bounds(f);
    if (law == VIC_LAW_V4_SMOOTH)
        vic_smooth_set_target(f, k_init, d_init);
    return 0;
}

int vic_filter_set_range(vic_filter *f, double k_max, double d_max)
{
    if (f == 0 || !(isfinite(k_max) && k_max >= 0.0) || !(isfinite(d_max) && d_max >= 0.0))
        return -1;
    f->k_max = k_max > f->k_max ? k_max : f->k_max;
    f->d_max = d_max > f->d_max ? d_max : f->d_max;
    vic_smooth_held_bounds(f);
    return 0;
}

int vic_filter_init_config(vic_filter *f, const vic_axis_config *c)
{
    int i, rc;
    double k_max = 0.0, d_max = 0.0;
    if (c == 0)
        return -1;
    rc = vic_filter_init(f, c->law, c->mass, c->beta, c->dt, c->k_init, c->d_init, c->alpha);
    if (rc != 0)
        return rc;
    for (i = 0; i < c->n_levels; ++i) {
        if (c->level_k[i] > k_max) k_max = c->level_k[i];
        if (c->level_d[i] > d_max) d_max = c->level_d[i];
    }
    return vic_filter_set_range(f, k_max, d_max);
}

void vic_filter_step(vic_filter *f, double k_des, double d_des, double *k_out, double *d_out)
{
    if (f->law == VIC_LAW_V4_SMOOTH)
        vic_smooth_step(f, k_des, d_des, k_out, d_out);
    else
        vic_paper_step(f, k_des, d_des, k_out, d_out);
}

long vic_filter_run(vic_filter *f, long n, const double *k_des, const double *d_des,
                    double *k_out, double *d_out)
{
    long i;
    for (i = 0; i < n; ++i)
        vic_filter_step(f, k_des[i], d_des[i], &k_out[i], &d_out[i]);
    return f->conflicts;
}

size_t vic_filter_sizeof(void) { return sizeof(vic_filter); }

void vic_config_desired(const vic_axis_config *c, long n, double *k_des, double *d_des)
{
    int i = 0;
    while (i + 1 < c->n_levels && c->level_start[i + 1] <= n)
        ++i;
    *k_des = c->level_k[i];
    *d_des = c->level_d[i];
}
