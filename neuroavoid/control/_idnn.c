/* ======================================================================================
 * IDNN (11) for one problem: rho (p), sigma (m); L (p x n), b (p), J (m x n), rdot (m),
 * box [lo, hi] (n); c = h / eps.
 * The exact check of a tick with its fallback (idnn_check), one control period (qp_tick), and
 * the tick's IDNN stage on the context's rows (idnn_tick).
 * ====================================================================================== */
#include "_idnn.h"
#include "_linalg.h"

static void idnn_output(const double *r, const double *s, const double *L, const double *J,
                        const double *lo, const double *hi, ptrdiff_t p, ptrdiff_t m, ptrdiff_t n,
                        double *v) {
    for (ptrdiff_t j = 0; j < n; j++) {
        double u = 0.0;
        for (ptrdiff_t i = 0; i < p; i++) u -= L[i * n + j] * r[i];
        for (ptrdiff_t i = 0; i < m; i++) u += J[i * n + j] * s[i];
        v[j] = na_clip(u, lo[j], hi[j]);
    }
}

static void idnn_steps(double *r, double *s, const double *L, const double *b, const double *J,
                       const double *rd, const double *lo, const double *hi, double c,
                       ptrdiff_t p, ptrdiff_t m, ptrdiff_t n, ptrdiff_t n_steps, double *v,
                       double *dr, double *ds) {
    for (ptrdiff_t it = 0; it < n_steps; it++) {
        idnn_output(r, s, L, J, lo, hi, p, m, n, v);
        for (ptrdiff_t i = 0; i < p; i++) {
            double lv = 0.0;
            for (ptrdiff_t j = 0; j < n; j++) lv += L[i * n + j] * v[j];
            double a = r[i] + lv - b[i];
            dr[i] = r[i] - (a > 0.0 ? a : 0.0);
        }
        for (ptrdiff_t i = 0; i < m; i++) {
            double jv = 0.0;
            for (ptrdiff_t j = 0; j < n; j++) jv += J[i * n + j] * v[j];
            ds[i] = jv - rd[i];
        }
        for (ptrdiff_t i = 0; i < p; i++) r[i] -= c * dr[i];
        for (ptrdiff_t i = 0; i < m; i++) s[i] -= c * ds[i];
    }
}

/* |a - b|_inf over n entries; NaN where an entry is NaN (fmax would drop it, and a NaN
 * command would pass the check). */
static double inf_gap(const double *a, const double *b, ptrdiff_t n) {
    double worst = 0.0;
    for (ptrdiff_t j = 0; j < n; j++) {
        double d = fabs(a[j] - b[j]);
        if (isnan(d)) return NAN;
        if (d > worst) worst = d;
    }
    return worst;
}

/* Largest KKT residual of (8) at v with multipliers rho: equality, inequality, dual sign,
 * complementarity, box. */
static double kkt_residual(const na_qp *q, const double *rho, const double *v) {
    double worst = 0.0;
    for (ptrdiff_t i = 0; i < q->m; i++) {
        double s = -q->rdot[i];
        for (ptrdiff_t j = 0; j < q->n; j++) s += q->J[i * q->n + j] * v[j];
        worst = na_fmax(worst, fabs(s));
    }
    for (ptrdiff_t i = 0; i < q->p; i++) {
        double s = -q->b[i];
        for (ptrdiff_t j = 0; j < q->n; j++) s += q->L[i * q->n + j] * v[j];
        worst = na_fmax(worst, na_fmax(0.0, s));
        worst = na_fmax(worst, na_fmax(0.0, -rho[i]));
        worst = na_fmax(worst, fabs(rho[i] * s));
    }
    for (ptrdiff_t j = 0; j < q->n; j++)
        worst = na_fmax(worst, na_fmax(na_fmax(q->lo[j] - v[j], v[j] - q->hi[j]), 0.0));
    return worst;
}
/* The fallback's task stage solves min 1/2 |J v - r|^2 + mu/2 |v|^2 under the rows and the
 * box as the identity-metric QP of na_qp_solve in x = (sqrt(mu) v, s), s = J v - r:
 * minimize 1/2 |x|^2  s.t.  [J / sqrt(mu), -I] x = r,  [L / sqrt(mu), 0] x <= b,
 * sqrt(mu) lo <= x_v <= sqrt(mu) hi (s free).  mu: the minimum-norm term's weight, small
 * beside the task's (1 mm/s of task velocity weighs as much as 1 rad/s of joint speed). */
#define NA_FALLBACK_MU 1e-6
/* [rad/s] how far above its least violation a row that no velocity of the box meets alone is
 * set on an unsafe tick (RELAX_MARGIN of neuroavoid.reference.velocity) */
#define NA_RELAX_MARGIN 1e-9

static size_t fallback_work_size(ptrdiff_t n, ptrdiff_t m, ptrdiff_t p) {
    ptrdiff_t k = n + m;
    return na_qp_work_size(k, m, p) + (size_t)((m + p) * k + 6 * k + 3 * (m + p) + 2 * k);
}

NA_EXPORT long long na_exact_work_size(long long n, long long m, long long p) {
    return (long long)na_qp_work_size(n, m, p) + 3 * p + 4 * n + 1 +
           (long long)fallback_work_size(n, m, p);
}

/* The task stage of the fallback (above), in work (fallback_work_size doubles): v (n) out,
 * *kkt: the largest KKT residual of that problem at v (stationarity, the rows, the box, the
 * multipliers' signs and complementarity).  Returns the solver's status. */
static int fallback_task(const na_qp *q, double *work, double *v, double *kkt, int *iters) {
    ptrdiff_t p = q->p, m = q->m, n = q->n, k = n + m;
    double *qw = work, *Ja = qw + na_qp_work_size(k, m, p), *La = Ja + m * k, *lo = La + p * k;
    double *hi = lo + k, *x = hi + k, *ye = x + k, *yi = ye + m, *yb = yi + p, *fk = yb + k;
    double *g = fk + m + p + 2 * k, mg, root = sqrt(NA_FALLBACK_MU);
    for (ptrdiff_t i = 0; i < m; i++)
        for (ptrdiff_t j = 0; j < k; j++)
            Ja[i * k + j] = j < n ? q->J[i * n + j] / root : (j - n == i ? -1.0 : 0.0);
    for (ptrdiff_t i = 0; i < p; i++)
        for (ptrdiff_t j = 0; j < k; j++) La[i * k + j] = j < n ? q->L[i * n + j] / root : 0.0;
    for (ptrdiff_t j = 0; j < k; j++) {
        lo[j] = j < n ? root * q->lo[j] : -INFINITY;
        hi[j] = j < n ? root * q->hi[j] : INFINITY;
    }
    int st = na_qp_solve(k, m, p, Ja, q->rdot, La, q->b, lo, hi, NULL, x, ye, yi, yb, fk, &mg,
                         qw, iters);
    if (st != NA_QP_SOLVED) return st;
    for (ptrdiff_t j = 0; j < n; j++) v[j] = x[j] / root;
    /* KKT of min 1/2 |J v - r|^2 + mu/2 |v|^2, L v <= b, lo <= v <= hi at v with the solver's
     * multipliers (its x + L'^T y_in - J'^T y_eq + y_box = 0, times sqrt(mu) in the v rows):
     * stationarity J^T (J v - r) + mu v + L^T y_in + sqrt(mu) y_box = 0, y_in >= 0, and
     * y_in (L v - b) = 0. */
    double res = 0.0;
    for (ptrdiff_t i = 0; i < m; i++) {
        double e = -q->rdot[i];
        for (ptrdiff_t j = 0; j < n; j++) e += q->J[i * n + j] * v[j];
        g[i] = e;
    }
    for (ptrdiff_t j = 0; j < n; j++) {
        double st_j = NA_FALLBACK_MU * v[j] + root * yb[j];
        for (ptrdiff_t i = 0; i < m; i++) st_j += q->J[i * n + j] * g[i];
        for (ptrdiff_t i = 0; i < p; i++) st_j += q->L[i * n + j] * yi[i];
        res = na_fmax(res, fabs(st_j));
        res = na_fmax(res, na_fmax(na_fmax(q->lo[j] - v[j], v[j] - q->hi[j]), 0.0));
    }
    for (ptrdiff_t i = 0; i < p; i++) {
        double lv = -q->b[i];
        for (ptrdiff_t j = 0; j < n; j++) lv += q->L[i * n + j] * v[j];
        res = na_fmax(res, na_fmax(lv, 0.0));
        res = na_fmax(res, na_fmax(-yi[i], 0.0));
        res = na_fmax(res, fabs(yi[i] * lv));
    }
    *kkt = res;
    return st;
}

/* Whether a tick's rounds past its period should stop before the budget: after at least
 * NA_IDNN_RATE_MIN rounds, the error's rate per round over the last NA_IDNN_RATE_ROUNDS
 * (seen: the errors after each round, a ring of NA_IDNN_RATE_ROUNDS + 1 by round number)
 * would take more than NA_IDNN_RATE_MARGIN times the rounds left to reach tol, or the error
 * did not shrink at all.  Such a tick lags at the budget too, and a lagging tick's command
 * and state are the exact solution's whatever the network did (idnn_check): the rest of the
 * budget would change nothing.  Measured (docs/reproduction.md, "IDNN rounds that cannot
 * succeed"): on the cluttered scenes most lagging ticks ran the whole budget while their
 * error shrank by about 1 % a round; a tick whose error drops suddenly late (an active
 * set that changes) can still be stopped, and lags where it would have been the network's
 * own (within tol: its command differs from the one sent by at most tol).  left: the rounds
 * the budget still has, a last part-round counted as its fraction. */
static int rounds_hopeless(const double *seen, long long rounds, double err, double tol,
                           double left) {
    if (rounds < NA_IDNN_RATE_MIN || rounds <= NA_IDNN_RATE_ROUNDS) return 0;
    double before = seen[(rounds - NA_IDNN_RATE_ROUNDS) % (NA_IDNN_RATE_ROUNDS + 1)];
    double rate = pow(err / before, 1.0 / NA_IDNN_RATE_ROUNDS);
    if (!(rate < 1.0)) return 1;
    return log(tol / err) / log(rate) > (double)NA_IDNN_RATE_MARGIN * left;
}

/* The check of a tick whose network output is v (n, in and out), state (rho, sigma):
 * - (8) solved exactly, |v - v*|_inf <= tol: ok, the network's v stands;
 * - solved, farther: lagging, v = v* and the network's state is moved to the exact
 *   multipliers (its equilibrium, v* = P_box(-L^T rho + J^T sigma)): no progress is lost and
 *   the next tick starts converged;
 * - certified infeasible (a Farkas vector, margin > 0): the fallback, by priority: every
 *   escape row and the box kept, then the task as close as they allow (the least-squares task
 *   velocity), then the smallest joint speed (fallback_task: min |J v - r|^2 + mu |v|^2 under
 *   the rows and the box, exact, with its KKT residual in x->fallback_kkt); sigma restarts
 *   from zero (there is no equality multiplier to wind up towards).  If even the rows and the
 *   box have no common point (unsafe): first each row that no velocity of the box meets even
 *   alone (a point the joints cannot move along its normal while an obstacle closes in) is
 *   relaxed to the least violation the box allows it, b_i -> min over the box of L_i v, the
 *   other rows kept as they are, and the task follows as closely as those allow (the same
 *   stages).  Where the rows still have no common point, every row is relaxed on top of that
 *   by the least uniform amount that leaves a velocity (b -> b' + t, by bisection; then the
 *   velocity closest to the clipped J^+ rdot).
 * Bounded cost: a few active-set changes per row (no iteration to a tolerance).  Returns the
 * status. */
static int idnn_check(const na_qp *q, double *rho, double *sigma, double tol, double *v,
                      na_exact *x, na_more *more) {
    ptrdiff_t p = q->p, m = q->m, n = q->n;
    double *qw = x->work, *scratch = qw + na_qp_work_size(n, m, p);
    double *bs = scratch, *yfall = bs + p, *base = yfall + p, *v_ref = base + p;
    double *ybox = v_ref + n;
    double *ffall = x->farkas + m + p + 2 * n, mfall;
    int it2;
    x->fallback_kkt = NAN;
    int st = na_qp_solve(n, m, p, q->J, q->rdot, q->L, q->b, q->lo, q->hi, NULL, x->v_star,
                         x->y_eq, x->y_in, x->y_box, x->farkas, &x->margin, qw, &x->iterations);
    if (st == NA_QP_SOLVED) {
        double err = inf_gap(v, x->v_star, n);
        /* Farther than tol: the network goes on, the same Euler steps in rounds of the
         * period's count, until its command is within tol or max_steps are done in all, or
         * (rounds_hopeless) its error no longer shrinks fast enough to get there. */
        if (more && err > tol && more->done < more->max_steps) {
            long long chunk = more->chunk > 0 ? more->chunk : 1, rounds = 0;
            double seen[NA_IDNN_RATE_ROUNDS + 1];
            while (err > tol && more->done < more->max_steps) {
                long long k = more->max_steps - more->done < chunk ? more->max_steps - more->done
                                                                    : chunk;
                idnn_steps(rho, sigma, q->L, q->b, q->J, q->rdot, q->lo, q->hi, more->cstep,
                           p, m, n, k, v, more->dr, more->ds);
                idnn_output(rho, sigma, q->L, q->J, q->lo, q->hi, p, m, n, v);
                more->done += k;
                err = inf_gap(v, x->v_star, n);
                seen[++rounds % (NA_IDNN_RATE_ROUNDS + 1)] = err;
                if (err > tol && rounds_hopeless(seen, rounds, err, tol,
                                                 (double)(more->max_steps - more->done) /
                                                     (double)chunk))
                    break;
            }
            *more->residual = kkt_residual(q, rho, v);
        }
        x->error = err;
        if (err <= tol) return NA_STATUS_OK;
        for (ptrdiff_t j = 0; j < n; j++) v[j] = na_clip(x->v_star[j], q->lo[j], q->hi[j]);
        if (p) memcpy(rho, x->y_in, sizeof(double) * (size_t)p);
        if (m) memcpy(sigma, x->y_eq, sizeof(double) * (size_t)m);
        return NA_STATUS_LAGGING;
    }
    x->error = NAN;
    if (st != NA_QP_INFEASIBLE) x->margin = NAN; /* not certified (the solver's cap) */
    for (ptrdiff_t i = 0; i < m; i++) sigma[i] = 0.0;
    na_pinv_apply(q->J, q->rdot, m, n, v_ref);
    for (ptrdiff_t j = 0; j < n; j++) v_ref[j] = na_clip(v_ref[j], q->lo[j], q->hi[j]);
    it2 = 0;
    int fb = fallback_task(q, ybox + n, v, &x->fallback_kkt, &it2);
    if (fb != NA_QP_SOLVED) {
        /* Unsafe.  The rows no velocity of the box meets alone, relaxed to their best. */
        int relaxed = 0;
        for (ptrdiff_t i = 0; i < p; i++) {
            double best = 0.0;
            for (ptrdiff_t j = 0; j < n; j++) {
                double l = q->L[i * n + j];
                best += l > 0.0 ? l * q->lo[j] : l * q->hi[j];
            }
            base[i] = q->b[i];
            /* (a hair above its best: the row alone then leaves a face of the box, not one
             * corner, which the active-set solver would see as infeasible by a rounding) */
            if (best > q->b[i]) base[i] = best + NA_RELAX_MARGIN, relaxed = 1;
        }
        if (relaxed) {
            na_qp q2 = *q;
            q2.b = base;
            fb = fallback_task(&q2, ybox + n, v, &x->fallback_kkt, &it2);
        }
    }
    if (fb != NA_QP_SOLVED) {
        /* The rows relaxed by the least uniform amount t that leaves a velocity (bisection;
         * t = max(-b') always does: v = 0 is in the box), then the projection. */
        x->fallback_kkt = NAN;
        double t_lo = 0.0, t_hi = 0.0;
        for (ptrdiff_t i = 0; i < p; i++) t_hi = na_fmax(t_hi, -base[i]);
        for (ptrdiff_t j = 0; j < n; j++) v[j] = na_clip(0.0, q->lo[j], q->hi[j]);
        for (int k = 0; k < 30 && t_hi - t_lo > 1e-9 * (1.0 + t_hi); k++) {
            double t = 0.5 * (t_lo + t_hi);
            for (ptrdiff_t i = 0; i < p; i++) bs[i] = base[i] + t;
            if (na_qp_solve(n, 0, p, NULL, NULL, q->L, bs, q->lo, q->hi, v_ref, ybox + n, NULL,
                            yfall, ybox, ffall, &mfall, qw, &it2) == NA_QP_SOLVED)
                t_hi = t;
            else
                t_lo = t;
        }
        for (ptrdiff_t i = 0; i < p; i++) bs[i] = base[i] + t_hi;
        if (na_qp_solve(n, 0, p, NULL, NULL, q->L, bs, q->lo, q->hi, v_ref, ybox + n, NULL,
                        yfall, ybox, ffall, &mfall, qw, &it2) == NA_QP_SOLVED)
            memcpy(v, ybox + n, sizeof(double) * (size_t)n);
    }
    x->iterations += it2;
    for (ptrdiff_t j = 0; j < n; j++) v[j] = na_clip(v[j], q->lo[j], q->hi[j]); /* rounding */
    double worst = 0.0;
    for (ptrdiff_t i = 0; i < p; i++) {
        double lv = -q->b[i];
        for (ptrdiff_t j = 0; j < n; j++) lv += q->L[i * n + j] * v[j];
        worst = na_fmax(worst, lv);
    }
    return worst > 1e-6 ? NA_STATUS_UNSAFE : NA_STATUS_INFEASIBLE;
}

/* One control period of the IDNN on problem q from its carried state (rho, sigma): Euler
 * steps, the KKT residual, and the exact check.  v (n) out; scratch dr (p), ds (m); *steps
 * (if not NULL): the Euler steps taken.  The stable step h eps shrinks with ||[L; J]||_F^2, so
 * the steps per period are capped at MAX_IDNN_STEPS: past it the network covers less than the
 * period (it lags, and the exact check sends v*), and no tick's cost grows without bound.
 * max_steps: where the command is then farther than tol from v*, the network goes on at the
 * same step, in rounds of the period's count, until within tol or max_steps in all (at most
 * MAX_IDNN_EXTRA; max_steps <= the period's count: the period alone, the paper's network).
 * Returns the status. */
static int qp_tick(const na_qp *q, double *rho, double *sigma, double dt, double eps, double tol,
                   long long max_steps, double *v, double *dr, double *ds, double *residual,
                   na_exact *x, long long *steps) {
    ptrdiff_t p = q->p, m = q->m, n = q->n;
    double norm2 = 0.0;
    for (ptrdiff_t i = 0; i < p * n; i++) norm2 += q->L[i] * q->L[i];
    for (ptrdiff_t i = 0; i < m * n; i++) norm2 += q->J[i] * q->J[i];
    double h = 1.0 / na_fmax(1.0, norm2);
    double cstep;
    long long n_steps = na_period_steps(dt, h, eps, NA_MAX_IDNN_STEPS, &cstep);
    idnn_steps(rho, sigma, q->L, q->b, q->J, q->rdot, q->lo, q->hi, cstep, p, m, n, n_steps, v,
               dr, ds);
    idnn_output(rho, sigma, q->L, q->J, q->lo, q->hi, p, m, n, v);
    *residual = kkt_residual(q, rho, v);
    if (max_steps > NA_MAX_IDNN_EXTRA) max_steps = NA_MAX_IDNN_EXTRA;
    na_more more = {dr, ds, cstep, n_steps, max_steps, n_steps, residual};
    int st = idnn_check(q, rho, sigma, tol, v, x, n_steps > 0 ? &more : NULL);
    if (steps) *steps = more.done;
    return st;
}

static int idnn_tick(na_ctrl *c) {
    long long n = c->n, m = c->m_task, rows = c->rows;
    double norm2 = 0.0;
    for (long long i = 0; i < rows * n; i++) norm2 += c->L[i] * c->L[i];
    for (long long i = 0; i < m * n; i++) norm2 += c->J[i] * c->J[i];
    for (long long i = 0; i < rows; i++)
        if (!isfinite(c->b[i])) return NA_ERR_NONFINITE;
    if (!isfinite(norm2)) return NA_ERR_NONFINITE;
    for (long long i = 0; i < m; i++)
        if (!isfinite(c->rdot_cmd[i])) return NA_ERR_NONFINITE;
    /* The start: the last tick's state, or its linear prediction (idnn_predict) where the
     * two ticks before were solved: rho of a row whose pair had rows in both, and sigma. */
    int predict = c->idnn_predict && c->solved_ticks >= 2;
    for (long long i = 0; i < rows; i++) {
        long long p = c->row_pair[i];
        double r = c->rho_present[p] ? c->rho_pair[p] : 0.0;
        if (predict && c->rho_present[p] && c->rho_prev_present[p])
            r = na_fmax(0.0, 2.0 * r - c->rho_prev[p]);
        c->rho[i] = r;
    }
    for (long long i = 0; i < m; i++) {
        double s = c->sigma[i];
        if (predict) c->sigma[i] = 2.0 * s - c->sigma_prev[i];
        c->sigma_prev[i] = s;
    }
    na_qp qp = {c->L, c->b, c->J, c->rdot_cmd, c->lo, c->hi, rows, m, n};
    na_exact x = {c->qp_work, c->v_star, c->y_eq, c->y_in, c->y_box, c->farkas, 0.0, 0.0, 0};
    c->status = qp_tick(&qp, c->rho, c->sigma, c->dt, c->eps_idnn, c->idnn_tol,
                        c->idnn_max_steps, c->v, c->dr, c->ds, &c->idnn_residual, &x, NULL);
    c->idnn_error = x.error;
    c->infeasibility_margin = x.margin;
    c->fallback_kkt = x.fallback_kkt;
    c->qp_iterations = x.iterations;
    int solved = c->status == NA_STATUS_OK || c->status == NA_STATUS_LAGGING;
    c->solved_ticks = solved ? (c->solved_ticks < 2 ? c->solved_ticks + 1 : 2) : 0;
    for (long long p = 0; p < c->n_pairs + c->n_self; p++) {
        c->rho_prev[p] = c->rho_pair[p];
        c->rho_prev_present[p] = c->rho_present[p];
        c->rho_present[p] = 0;
    }
    for (long long i = 0; i < rows; i++) {
        c->rho_pair[c->row_pair[i]] = c->rho[i];
        c->rho_present[c->row_pair[i]] = 1;
    }
    return NA_ERR_OK;
}
