/* ======================================================================================
 * One hull network's flow for one tick, whichever its two sides (an obstacle pair's or a
 * self pair's, _pairs.c and _self.c): the facets it runs on (all of a side's, or the kept
 * subset around the network's own point), the rest test, the control period's Euler steps
 * (_hull.c) and the certified bound it returns.
 * ====================================================================================== */
#include "_flow.h"
#include "_gpnn.h"
#include "_kinematics.h"
#include "_linalg.h"

/* Facets of one side for this tick: all of them, or (more than NA_PRUNE_ABOVE) the kept
 * subset around the other side's point (na_prune_select), gathered into As, es, nus. */
static ptrdiff_t gather_facets(const double *A, const double *e, const double *nu, long long nf,
                               long long above, long long n_skel, long long n_local,
                               const double *pt, double *As, double *es, double *nus,
                               long long *idx, const double **Au, const double **eu,
                               double **nuu, double *nu_full) {
    if (nf <= above) {
        *Au = A, *eu = e, *nuu = nu_full;
        return (ptrdiff_t)nf;
    }
    long long k = prune_at(A, NULL, 0, e, nu, pt, nf, n_skel, n_local, 1, idx);
    for (long long i = 0; i < k; i++) {
        memcpy(As + 3 * i, A + 3 * idx[i], 3 * sizeof(double));
        es[i] = e[idx[i]], nus[i] = nu[idx[i]];
    }
    *Au = As, *eu = es, *nuu = nus;
    return (ptrdiff_t)k;
}

/* ||A||_2 of unit rows from their Gram matrix G = A^T A (3 x 3), rounded up: the Euler step of
 * the rows the network runs on this tick.  The square root of an upper bound on G's largest
 * eigenvalue: its closed form (sym3_max_eig, whose error near a double root is ~1e-8) raised
 * by 1e-7 of itself and certified by a Cholesky factorisation of (bound I - G) (positive
 * definite: the bound is above every eigenvalue; the rounding of so small a matrix is ~1e-16
 * of it); where that fails, Jacobi's eigenvalues. */
static double gram_norm(const double *G) {
    double lam = sym3_max_eig(G);
    double up = lam + 1e-7 * fabs(lam);
    double m00 = up - G[0], m01 = -G[1], m02 = -G[2], m11 = up - G[4], m12 = -G[5],
           m22 = up - G[8];
    if (m00 > 0.0) {
        double s11 = m11 - m01 * m01 / m00, s12 = m12 - m01 * m02 / m00;
        double s22 = m22 - m02 * m02 / m00;
        if (s11 > 0.0 && s22 - s12 * s12 / s11 > 0.0) return sqrt(up) * (1.0 + 1e-9);
    }
    double J[9], V[9], eig[3];
    memcpy(J, G, sizeof J); /* Jacobi works in place */
    na_jacobi(J, V, 3, eig);
    return sqrt(na_fmax(na_fmax(eig[0], eig[1]), na_fmax(eig[2], 0.0))) * (1.0 + 1e-9);
}

/* Only the kept facets carry multipliers to the next tick. */
static void scatter_facets(double *nu, long long nf, long long above, const double *nus,
                           const long long *idx, ptrdiff_t k) {
    if (nf <= above) return;
    memset(nu, 0, (size_t)nf * sizeof(double));
    for (ptrdiff_t i = 0; i < k; i++) nu[idx[i]] = nus[i];
}

/* How far the network's points may be from the critical ones: |OC| less the certified bound
 * (hull_bound at these points, written to bound) when O lies in its set and C in the piece
 * (every facet, not only the kept ones, within feas): then |OC| >= the distance >= the
 * bound.  Infinite while either is outside (bound then untouched).  Bsoa, f (nbf facets): all
 * of the piece's facets, in its own frame by coordinate (rows bstride apart), where C is xl;
 * A, e (naf): all of the other side's (a polytope, hp->nf > 0; else its exact shape in hp). */
static double hull_gap_sets(const double *Bsoa, long long bstride, const double *f,
                            long long nbf, const double *A, const double *e, long long naf,
                            const double *z, const double *x, const double *xl,
                            const hull_verts *W, const double *V, long long nv, const double *R,
                            const double *pos, const hull_problem *hp, double feas,
                            double *bound) {
    const double *bx = Bsoa, *by = bx + bstride, *bz = by + bstride;
    double x0 = xl[0], x1 = xl[1], x2 = xl[2], worst = -INFINITY;
#pragma omp simd reduction(max : worst) /* every facet, in vector lanes: no early exit */
    for (long long i = 0; i < nbf; i++) {
        double v = bx[i] * x0 + by[i] * x1 + bz[i] * x2 - f[i];
        worst = v > worst ? v : worst;
    }
    if (worst > feas) return INFINITY;
    if (hp->nf > 0) {
        for (long long i = 0; i < naf; i++)
            if (A[3 * i] * z[0] + A[3 * i + 1] * z[1] + A[3 * i + 2] * z[2] - e[i] > feas)
                return INFINITY;
    } else {
        double pz[3], dz = 0.0;
        capsule_project(z, hp->p, hp->v, hp->h, hp->r, pz);
        for (int j = 0; j < 3; j++) dz += (pz[j] - z[j]) * (pz[j] - z[j]);
        if (sqrt(dz) > feas) return INFINITY;
    }
    double dd = 0.0;
    for (int j = 0; j < 3; j++) dd += (x[j] - z[j]) * (x[j] - z[j]);
    *bound = hull_bound(z, x, W, V, nv, R, pos, hp);
    return sqrt(dd) - *bound;
}

/* The facets a hull pair's network runs on for a while (gathered: all of them, or the kept
 * subsets around the network's own points) and their multipliers. */
typedef struct {
    double As[3 * NA_PRUNE_KEEP], es[NA_PRUNE_KEEP], nus[NA_PRUNE_KEEP];
    double Bs[3 * NA_PRUNE_KEEP], fs[NA_PRUNE_KEEP], mus[NA_PRUNE_KEEP], *nuu, *muu;
    long long ia[NA_PRUNE_KEEP], ib[NA_PRUNE_KEEP];
    hull_cols ca, cb; /* the same by coordinate, for the steps (flow_columns) */
} hull_rows;

static void flow_columns(const hull_problem *hp, hull_rows *hr) {
    hull_columns(hp->A, hp->nf, &hr->ca);
    hull_columns(hp->B, hp->nb, &hr->cb);
}

/* ||K||_2 = max(||A||, ||B||) of the facets a flow steps on, from the Gram matrices their
 * columns carry (flow_columns). */
static double flow_norm(const hull_rows *hr) {
    return na_fmax(gram_norm(hr->ca.G), gram_norm(hr->cb.G));
}

/* A world point in the x side's frame. */
static void flow_local(const hull_flow *fl, const double *y, double *out) {
    const double *R = fl->Rx, *p = fl->px;
    for (int i = 0; i < 3; i++)
        out[i] = R[i] * (y[0] - p[0]) + R[3 + i] * (y[1] - p[1]) + R[6 + i] * (y[2] - p[2]);
}

static void flow_gather(const hull_flow *fl, hull_problem *hp, hull_rows *hr) {
    hr->nuu = fl->nu;
    hp->nf = fl->na ? gather_facets(fl->A, fl->e, fl->nu, fl->na, fl->a_above, fl->a_skel,
                                    fl->a_local, fl->z, hr->As, hr->es, hr->nus, hr->ia, &hp->A,
                                    &hp->e, &hr->nuu, fl->nu)
                    : 0;
    /* the piece's kept facets (all of them up to NA_HULL_SKELETON + NA_HULL_LOCAL), in the
     * world; their multipliers gathered where pruned */
    long long above = NA_HULL_SKELETON + NA_HULL_LOCAL, k = fl->nb;
    if (fl->nb > above) {
        double xl[3];
        flow_local(fl, fl->x, xl);
        k = prune_at(fl->B, fl->Bsoa, fl->bstride, fl->f, fl->mu, xl, fl->nb, NA_HULL_SKELETON,
                     NA_HULL_LOCAL, 1, hr->ib);
        for (long long i = 0; i < k; i++) hr->mus[i] = fl->mu[hr->ib[i]];
        hr->muu = hr->mus;
    } else {
        for (long long i = 0; i < k; i++) hr->ib[i] = i;
        hr->muu = fl->mu;
    }
    for (long long i = 0; i < k; i++)
        hr->fs[i] = world_halfspace(fl->Rx, fl->px, fl->B + 3 * hr->ib[i], fl->f[hr->ib[i]],
                                    hr->Bs + 3 * i);
    hp->B = hr->Bs, hp->f = hr->fs, hp->nb = k;
}

static void flow_scatter(const hull_flow *fl, const hull_problem *hp, const hull_rows *hr) {
    if (hp->nf) scatter_facets(fl->nu, fl->na, fl->a_above, hr->nuu, hr->ia, hp->nf);
    scatter_facets(fl->mu, fl->nb, NA_HULL_SKELETON + NA_HULL_LOCAL, hr->muu, hr->ib, hp->nb);
}

static double flow_gap(const hull_flow *fl, const hull_problem *hp, double *bound) {
    double xl[3];
    flow_local(fl, fl->x, xl);
    return hull_gap_sets(fl->Bsoa, fl->bstride, fl->f, fl->nb, fl->A, fl->e, fl->na, fl->z,
                         fl->x, xl, &fl->W, fl->V, fl->nv, fl->R, fl->pos, hp, fl->feas, bound);
}

/* The network's flow for one tick from its state: with prime, first run to the equilibrium
 * in rounds of 500 steps, the kept facets chosen anew each round (as each tick chooses
 * them); then the control period's flow, stopped once its points are certified (flow_gap
 * below fl->gap, checked every NA_HULL_CHECK steps: the rest of the flow could move them by
 * no more than that).  residual (NULL: not wanted): the KKT residual of the kept facets.
 * Returns the certified bound along the network's direction x - z or along the direction
 * that certified the most at the last tick (fl->dir; any direction gives a valid bound),
 * whichever certifies more; the better one is carried on.  carried: the bound along fl->dir
 * (the caller's pause test measured it on these vertices), or 0 for none (a cold start). */
static double flow_run(na_ctrl *c, const hull_flow *fl, hull_problem *hp, int prime,
                       double carried, double *residual) {
    double *z = fl->z, *x = fl->x;
    hull_rows hr;
    if (prime)
        for (long long steps = 0; steps < c->prime_steps; steps += 500) {
            flow_gather(fl, hp, &hr);
            double b;
            int rests = !(hull_residual(hp, z, x, hr.nuu, hr.muu, c->rn, c->rm) > c->prime_tol);
            if (rests && flow_gap(fl, hp, &b) < fl->gap) break;
            flow_columns(hp, &hr);
            hull_steps(hp, &hr.ca, &hr.cb, z, x, hr.nuu, hr.muu,
                       hull_h_over_eps(flow_norm(&hr), c->step_scale), 500);
            flow_scatter(fl, hp, &hr);
        }
    flow_gather(fl, hp, &hr);
    /* at rest (the points certified before a step, or after some): the bound at these
     * points is flow_gap's; the step size (||K||_2) is needed only where the network steps */
    double bound = NAN, b;
    if (flow_gap(fl, hp, &b) < fl->gap) {
        bound = b;
    } else {
        flow_columns(hp, &hr); /* the facets this tick's steps run on */
        double cstep;
        long long n_steps =
            na_period_steps(c->dt, hull_h_over_eps(flow_norm(&hr), c->step_scale), c->eps_gpnn,
                            NA_MAX_GPNN_STEPS, &cstep);
        if (n_steps > NA_HULL_MAX_STEPS) n_steps = NA_HULL_MAX_STEPS;
        for (long long done = 0; done < n_steps; done += NA_HULL_CHECK) {
            if (done > 0 && flow_gap(fl, hp, &b) < fl->gap) {
                bound = b;
                break;
            }
            long long k = n_steps - done < NA_HULL_CHECK ? n_steps - done : NA_HULL_CHECK;
            hull_steps(hp, &hr.ca, &hr.cb, z, x, hr.nuu, hr.muu, cstep, k);
            c->hull_steps_done += k;
        }
    }
    if (residual) *residual = hull_residual(hp, z, x, hr.nuu, hr.muu, c->rn, c->rm);
    flow_scatter(fl, hp, &hr);
    if (isnan(bound)) bound = hull_bound(z, x, &fl->W, fl->V, fl->nv, fl->R, fl->pos, hp);
    if (carried > bound)
        bound = carried;
    else
        for (int j = 0; j < 3; j++) fl->dir[j] = x[j] - z[j];
    /* Points that leave a gap (a slow network, or one whose kept facets alternate): a better
     * separating direction, searched from the best so far, carried on where it is better. */
    double oc[3] = {x[0] - z[0], x[1] - z[1], x[2] - z[2]}, best[3];
    if (sqrt(oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2]) - bound > NA_HULL_REFINE_GAP) {
        double refined = hull_refine(fl->dir, NA_HULL_REFINE_ROUNDS, &fl->W, fl->V, fl->nv,
                                     fl->R, fl->pos, hp, best);
        if (refined > bound) {
            bound = refined;
            for (int j = 0; j < 3; j++) fl->dir[j] = best[j];
        }
    }
    return bound;
}
