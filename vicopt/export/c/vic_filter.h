/*
 * vic_filter.h -- online passivity filters of variable impedance profiles, C99.
 *
 * Part of vicopt (docs/export.md). Hand-written mirror of the Python steppers
 *   vicopt/filters/paper.py   MultiLevelFilter, laws "v2" (paper (19)) and "v4" (paper (36))
 *   vicopt/filters/smooth.py  SmoothV4Filter ("v4-smooth", exact V4 conditions (29)-(30))
 * operation by operation, so that a step gives the same doubles as the Python step when compiled
 * without floating-point contraction (gcc: -ffp-contract=off, the default with -std=c99; the
 * source sets the STDC FP_CONTRACT pragma for compilers that honour it) and without -ffast-math.
 *
 * One filter object per impedance axis. Units: stiffness k [N/m] (N m/rad on rotations), damping
 * d [N s/m] (N m s/rad), mass m [kg] (kg m^2), gain beta [1/s], control period dt [s].
 *
 * Real-time use: vic_filter_init() once, then vic_filter_step() once per control cycle. The step
 * allocates nothing, takes no lock, calls no library function other than sqrt(), and runs in
 * bounded time.
 *
 *   vic_filter f;
 *   if (vic_filter_init(&f, VIC_LAW_V4_SMOOTH, 10.0, 10.0, 0.002, 2.0, 0.894, 0.0) != 0) abort();
 *   for (;;) {                              // every 2 ms
 *       double k, d;
 *       vic_filter_step(&f, k_desired, d_desired, &k, &d);   // k, d: apply now (t_n)
 *   }
 */
#ifndef VIC_FILTER_H
#define VIC_FILTER_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Filter laws (the names of vicopt.filters.METHODS). */
enum vic_law {
    VIC_LAW_V2 = 0,        /**< paper (19): gammadot = min(beta (1 - gamma), a gamma + b) */
    VIC_LAW_V4 = 1,        /**< paper (36): gammadot = min(h2, h3, beta (1 - gamma)) */
    VIC_LAW_V4_SMOOTH = 2  /**< second-order V4 filter, exact (29)-(30) on the sampled profile */
};

/** One transition (k0, d0) -> (k1, d1) and the coefficients of (18), (31), (33), (35). */
typedef struct {
    double k0, d0, k1, d1;   /**< anchor and target [N/m], [N s/m] */
    double dk, dd;           /**< k1 - k0, d1 - d0 */
    double a1, a2, a3, a4, a5, a6;  /**< coefficients of (31) */
    double v2a, v2b, v2den;  /**< V2 bound (18): a gamma + b, valid where v2den > 0 */
    int moving;              /**< dk != 0 or dd != 0 */
} vic_segment;

/** State of one axis's filter. Plain data: copy it to snapshot the filter. */
typedef struct {
    int law;                 /**< enum vic_law */
    double m, beta, dt, alpha;  /**< mass, gain, period, alpha of V2 [1/s] (law V2 only) */
    vic_segment seg;         /**< current transition (laws V2, V4) */
    double gamma;            /**< switching variable gamma[n] of the current transition (V2, V4) */
    double k, d;             /**< output at the next step, k[n], d[n] (smooth law only) */
    double k1, d1;           /**< current target level (smooth law only) */
    double kdot, ddot;       /**< (k[n] - k[n-1]) / dt, (d[n] - d[n-1]) / dt (smooth law only) */
    double tol;              /**< rounding margin kept on (30) [N/(m s)] (smooth law only) */
    double r_prev;           /**< kdot + alpha ddot of the previous forward step (law V2 only) */
    long guarded;            /**< samples where the V2 central-difference guard slowed the step */
    long n;                  /**< steps taken */
    long conflicts;          /**< samples where (29)-(30) left no admissible rate (smooth) */
    double k_max, d_max;     /**< range of the run [N/m], [N s/m] (smooth law: held storage) */
    double rise_cap;         /**< largest damping rise ratio per period (smooth law) */
    double eps_max;          /**< epsilon the held storage plans for (smooth law) */
    int held;                /**< 1: the held-storage constraints apply (smooth law) */
} vic_filter;

/** Configuration of one axis, as written by `vicopt export --format c` into vic_problem.h. */
typedef struct {
    const char *axis;        /**< "x", "y", "z", "rx", "ry" or "rz" */
    int law;                 /**< enum vic_law */
    double mass, beta, dt, k_init, d_init, alpha;
    int n_levels;            /**< desired levels of the problem on this axis */
    const long *level_start; /**< first sample index of each level (level_start[0] == 0) */
    const double *level_k;   /**< desired stiffness of each level [N/m] */
    const double *level_d;   /**< desired damping of each level [N s/m] */
} vic_axis_config;

/**
 * Initialise a filter at rest at (k_init, d_init), the output of the first step.
 *
 * Returns 0, or -1 (leaving *f unchanged) if law is unknown, mass, dt or beta is not a
 * positive finite number, k_init or d_init is negative or not finite, or alpha is negative or
 * not finite.
 */
int vic_filter_init(vic_filter *f, int law, double mass, double beta, double dt,
                    double k_init, double d_init, double alpha);

/** vic_filter_init() from a generated axis configuration (and vic_filter_set_range() with
 *  the largest desired stiffness and damping of its levels). */
int vic_filter_init_config(vic_filter *f, const vic_axis_config *c);

/**
 * Smooth law: the largest stiffness [N/m] and damping [N s/m] the run will ask for, so that the
 * output passes the held-profile certificate (docs/sampled.md, the held V3 storage) from the
 * first sample on. Without it the filter plans with the largest targets seen so far. Call it
 * after vic_filter_init(). Returns 0, or -1 if a value is negative or not finite.
 */
int vic_filter_set_range(vic_filter *f, double k_max, double d_max);

/**
 * One control cycle: write the output (k[n], d[n]) to apply at t_n, then advance the state to
 * t_{n+1} with the desired level (k_des, d_des) = (kbar[n], dbar[n]).
 */
void vic_filter_step(vic_filter *f, double k_des, double d_des, double *k_out, double *d_out);

/** n steps over arrays (batch form of vic_filter_step); returns f->conflicts afterwards. */
long vic_filter_run(vic_filter *f, long n, const double *k_des, const double *d_des,
                    double *k_out, double *d_out);

/** sizeof(vic_filter), for bindings from other languages. */
size_t vic_filter_sizeof(void);

/** Desired level of a generated axis configuration at sample index n (n >= 0). */
void vic_config_desired(const vic_axis_config *c, long n, double *k_des, double *d_des);

#ifdef __cplusplus
}
#endif

#endif /* VIC_FILTER_H */
