/* Liu's tangent half-planes of every path segment (steps 3-5 of cobra_cli/planning/corridor.py's
 * docstring), in C: the same algorithm, in the same order, as corridor._tangent_halfplanes (the numpy
 * reference, which runs when this library cannot be built). Built once per machine by
 * cobra_cli/cbuild.py and called through ctypes (corridor._native_tangent).
 *
 * Inputs (row-major float64):
 *   wp (S+1, 2) segment ends; F (S, 11) per segment u (2), w (2), c (2), a, R's box hi (2) and -lo (2);
 *   RS (S, 8, 8) R's sides: edge start (2), edge vector (2), outward normal (2), offset, edge exists;
 *   packed (P, W, 8) polygon pieces: vertex, edge vector, outward normal, offset, edge exists;
 *   box_key (P, 4) xmin, ymin, -xmax, -ymax; discs (D, 3) cx, cy, r; disc_key (D, 4) as box_key;
 *   unit (n_sides, 2, 2) edges of the polygon circumscribing the unit circle;
 *   body (nbody, 2) points kept in polygon 0 when nbody > 0 (the start body's ends; a bridge's box).
 * Outputs: out_n (S, cap, 2), out_b (S, cap), out_cnt (S): the chosen half-planes n x <= b per segment.
 * Returns 0, or -1 if memory ran out or cap was too small (the caller then uses the numpy code).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Plain double arithmetic and libm's hypot: the half-planes agree with the numpy code's to rounding
 * (1e-9 m and better, tests/planning/test_corridor_kernel.py), not to the bit (numpy's matmul may round a
 * two-term product differently, for example with an FMA inside BLAS). */
#define EPS_OFFSET 1e-9
#define T_EMPTY 1e-12
#define PAR_TOL 1e-9

typedef struct {
    int seg, disc, first, nslot; /* disc: -1 for a polygon piece, else the disc's index */
    double r, cx, cy, dist, gx, gy, nx, ny;
} Pair;

/* closest point on the segment s0 -> s0 + e to p (fmin / fmax: a zero-length segment gives t = 0) */
static double pt_seg(double px, double py, double sx, double sy, double ex, double ey, double *cx, double *cy) {
    double ee = ex * ex + ey * ey;
    double t = fmin(fmax(((px - sx) * ex + (py - sy) * ey) / ee, 0.0), 1.0);
    *cx = sx + t * ex;
    *cy = sy + t * ey;
    return hypot(px - *cx, py - *cy);
}

/* smallest b^2 at which x^2/a^2 + y^2/b^2 = 1 touches the slot (x0, y0) -> (x1, y1) (corridor._shrink_b2) */
static double shrink_b2(double x0, double y0, double x1, double y1, double a) {
    double xa = x0 / a;
    double vb = fabs(x0) < a ? y0 * y0 / (1.0 - xa * xa) : INFINITY;
    double ex = x1 - x0, ey = y1 - y0, ll = ex * ex + ey * ey, ln = sqrt(ll);
    double nx = ey / ln, ny = -ex / ln, d = nx * x0 + ny * y0, aanx = a * a * nx;
    double b2 = (d * d - aanx * nx) / (ny * ny);
    double s = ((aanx / d - x0) * ex + (b2 * ny / d - y0) * ey) / ll;
    double e = (b2 > 0 && fabs(s - 0.5) <= 0.5) ? b2 : INFINITY;
    return vb < e ? vb : e;
}

/* support of pair j along n: min over its points of n.x, minus its radius */
static double support(const Pair *pj, const double *SE, double nx, double ny) {
    if (pj->disc >= 0) return pj->cx * nx + pj->cy * ny - pj->r;
    double m = INFINITY;
    for (int v = pj->first; v < pj->first + pj->nslot; v++) {
        const double *q = SE + 4 * v;
        double a = q[0] * nx + q[1] * ny, b = q[2] * nx + q[3] * ny;
        if (a < m) m = a;
        if (b < m) m = b;
    }
    return m;
}

/* Euclidean separating half-plane between the hull of keep (k points) and pair pr
 * (corridor._keep_separating); 0 if they meet */
static int keep_separating(const double *keep, int k, const Pair *pr, const double *SE, double *n_out, double *off_out) {
    /* the keep points' pairs (i < j, row-major: the hull's edges and diagonals) are walked by the loops
     * "for i, for j > i" below; k >= 2 always (the segment's two ends) */
    double kx = 0, ky = 0, ox = 0, oy = 0;
    if (pr->disc >= 0) {
        double best = INFINITY;
        for (int i = 0; i < k; i++)
            for (int j = i + 1; j < k; j++) {
                double cx, cy;
                const double *k0 = keep + 2 * i, *k1 = keep + 2 * j;
                double d = pt_seg(pr->cx, pr->cy, k0[0], k0[1], k1[0] - k0[0], k1[1] - k0[1], &cx, &cy);
                if (d < best) { best = d; kx = cx; ky = cy; }
            }
        ox = pr->cx; oy = pr->cy;
    } else {
        double d1 = INFINITY, d2 = INFINITY, c1x = 0, c1y = 0, k1x = 0, k1y = 0, c2x = 0, c2y = 0, p2x = 0, p2y = 0;
        for (int a = 0; a < k; a++) /* keep points to the piece's slots */
            for (int v = pr->first; v < pr->first + pr->nslot; v++) {
                const double *q = SE + 4 * v;
                double cx, cy;
                double d = pt_seg(keep[2 * a], keep[2 * a + 1], q[0], q[1], q[2] - q[0], q[3] - q[1], &cx, &cy);
                if (d < d1) { d1 = d; c1x = cx; c1y = cy; k1x = keep[2 * a]; k1y = keep[2 * a + 1]; }
            }
        for (int end = 0; end < 2; end++) /* the piece's points (slot starts, then ends) to the keep segments */
            for (int v = pr->first; v < pr->first + pr->nslot; v++) {
                double px = SE[4 * v + 2 * end], py = SE[4 * v + 2 * end + 1];
                for (int i = 0; i < k; i++)
                    for (int j = i + 1; j < k; j++) {
                        const double *k0 = keep + 2 * i, *k1 = keep + 2 * j;
                        double cx, cy;
                        double d = pt_seg(px, py, k0[0], k0[1], k1[0] - k0[0], k1[1] - k0[1], &cx, &cy);
                        if (d < d2) { d2 = d; c2x = cx; c2y = cy; p2x = px; p2y = py; }
                    }
            }
        if (d1 <= d2) { kx = k1x; ky = k1y; ox = c1x; oy = c1y; }
        else { kx = c2x; ky = c2y; ox = p2x; oy = p2y; }
    }
    double dx = ox - kx, dy = oy - ky, dist = hypot(dx, dy);
    if (dist <= 1e-12) return 0;
    double nx = dx / dist, ny = dy / dist, off;
    if (pr->disc >= 0) off = nx * pr->cx + ny * pr->cy - pr->r;
    else off = support(pr, SE, nx, ny);
    double mk = -INFINITY;
    for (int a = 0; a < k; a++) {
        double v = keep[2 * a] * nx + keep[2 * a + 1] * ny;
        if (v > mk) mk = v;
    }
    if (off - mk <= 1e-12) return 0;
    n_out[0] = nx; n_out[1] = ny; *off_out = off;
    return 1;
}

/* Cyrus-Beck: the part t in [t0, t1] of xs + t xd inside every row of Z (nz rows of 8); 0 if empty */
static int clip_t(double xs, double ys, double xd, double yd, const double *const *Z, int nz, double *t0o, double *t1o) {
    double t0 = 0.0, t1 = 1.0;
    int par_ok = 1;
    for (int k = 0; k < nz; k++) {
        const double *z = Z[k];
        double num = z[6] - (xs * z[4] + ys * z[5]);
        double den = xd * z[4] + yd * z[5];
        double r = num / den;
        if (den > 1e-13) { if (r < t1) t1 = r; }
        else if (den < -1e-13) { if (r > t0) t0 = r; }
        if (!(fabs(den) > 1e-13 || num >= -PAR_TOL)) par_ok = 0;
    }
    *t0o = t0; *t1o = t1;
    return (t1 > t0 + T_EMPTY) && par_ok;
}

int cobra_tangent(int S, const double *wp, const double *F, const double *RS, int P, int W, const double *packed,
                  const double *box_key, int D, const double *discs, const double *disc_key, int n_sides,
                  const double *unit, double r_keep, int nbody, const double *body, double r_body, int cap,
                  double *out_n, double *out_b, int *out_cnt) {
    int maxpairs = S * (P + D) + 1;
    int maxslots = S * (P * (W + 8) + D * n_sides) + 1;
    Pair *pairs = malloc(sizeof(Pair) * maxpairs);
    double *SE = malloc(sizeof(double) * 4 * maxslots);
    int *order = malloc(sizeof(int) * maxpairs);
    char *alive = malloc(maxpairs);
    const double **Z = malloc(sizeof(double *) * (W + 8));
    double *keep = malloc(sizeof(double) * 2 * (2 + nbody));
    int rc = -1;
    if (!pairs || !SE || !order || !alive || !Z || !keep) goto done;
    memset(out_cnt, 0, sizeof(int) * S);

    /* polygon pieces whose bounding box meets R's; no clipping at all if every vertex of every such
     * piece lies inside its R (as the numpy code decides it, for all pairs at once) */
    int all_inside = 1;
    for (int s = 0; s < S && all_inside; s++) {
        const double *hn = F + 11 * s + 7, *R = RS + 64 * s;
        for (int j = 0; j < P && all_inside; j++) {
            const double *bk = box_key + 4 * j;
            if (!(bk[0] <= hn[0] && bk[1] <= hn[1] && bk[2] <= hn[2] && bk[3] <= hn[3])) continue;
            for (int w = 0; w < W && all_inside; w++) {
                const double *K = packed + 8 * (W * j + w);
                for (int q = 0; q < 8; q++)
                    if (!(K[0] * R[8 * q + 4] + K[1] * R[8 * q + 5] <= R[8 * q + 6])) { all_inside = 0; break; }
            }
        }
    }
    int G = 0, nsl = 0;
    for (int s = 0; s < S; s++) {
        const double *f = F + 11 * s, *hn = f + 7, *R = RS + 64 * s;
        for (int j = 0; j < P; j++) {
            const double *bk = box_key + 4 * j;
            if (!(bk[0] <= hn[0] && bk[1] <= hn[1] && bk[2] <= hn[2] && bk[3] <= hn[3])) continue;
            const double *K = packed + 8 * W * j;
            int v0 = nsl;
            if (all_inside) {
                for (int w = 0; w < W; w++) {
                    const double *kw = K + 8 * w;
                    if (!(kw[7] > 0.0)) continue;
                    double *o = SE + 4 * nsl++;
                    o[0] = kw[0]; o[1] = kw[1]; o[2] = kw[0] + kw[2]; o[3] = kw[1] + kw[3];
                }
            } else {
                int nz = W + 8;
                for (int w = 0; w < W; w++) Z[w] = K + 8 * w;
                for (int q = 0; q < 8; q++) Z[W + q] = R + 8 * q;
                double area = 0.0;
                for (int m = 0; m < nz; m++) {
                    const double *z = Z[m];
                    double t0, t1;
                    int ok = clip_t(z[0], z[1], z[2], z[3], Z, nz, &t0, &t1) && z[7] > 0.0;
                    if (!ok) continue;
                    double *o = SE + 4 * nsl++;
                    o[0] = z[0] + t0 * z[2]; o[1] = z[1] + t0 * z[3];
                    o[2] = z[0] + t1 * z[2]; o[3] = z[1] + t1 * z[3];
                    double q0x = o[0] - f[4], q0y = o[1] - f[5], q1x = o[2] - f[4], q1y = o[3] - f[5];
                    area += q0x * q1y - q0y * q1x;
                }
                if (!(area > 2e-14)) { nsl = v0; continue; } /* only touches R */
            }
            if (nsl == v0) continue;
            Pair *p = pairs + G++;
            p->seg = s; p->disc = -1; p->first = v0; p->nslot = nsl - v0; p->r = 0.0; p->cx = p->cy = 0.0;
        }
    }
    for (int s = 0; s < S; s++) {
        const double *hn = F + 11 * s + 7, *R = RS + 64 * s;
        for (int d = 0; d < D; d++) {
            const double *bk = disc_key + 4 * d;
            if (!(bk[0] <= hn[0] && bk[1] <= hn[1] && bk[2] <= hn[2] && bk[3] <= hn[3])) continue;
            double cx = discs[3 * d], cy = discs[3 * d + 1], r = discs[3 * d + 2];
            int meet = 1;
            for (int q = 0; q < 8; q++)
                if (!(R[8 * q + 4] * cx + R[8 * q + 5] * cy <= R[8 * q + 6])) { meet = 0; break; }
            if (!meet) {
                double best = INFINITY;
                for (int q = 0; q < 8; q++) {
                    if (!(R[8 * q + 7] > 0.0)) continue;
                    double px, py;
                    double dd = pt_seg(cx, cy, R[8 * q], R[8 * q + 1], R[8 * q + 2], R[8 * q + 3], &px, &py);
                    if (dd < best) best = dd;
                }
                meet = best < r;
            }
            if (!meet) continue;
            Pair *p = pairs + G++;
            p->seg = s; p->disc = d; p->first = nsl; p->nslot = n_sides; p->r = r; p->cx = cx; p->cy = cy;
            for (int k = 0; k < n_sides; k++) {
                double *o = SE + 4 * nsl++;
                const double *u = unit + 4 * k;
                o[0] = cx + r * u[0]; o[1] = cy + r * u[1]; o[2] = cx + r * u[2]; o[3] = cy + r * u[3];
            }
        }
    }
    if (!G) { rc = 0; goto done; }

    /* ellipse: shrink the minor axis of each segment's ellipse until it touches the nearest piece */
    double *bm = malloc(sizeof(double) * S);
    if (!bm) goto done;
    for (int s = 0; s < S; s++) bm[s] = F[11 * s + 6] * F[11 * s + 6];
    for (int g = 0; g < G; g++) {
        Pair *p = pairs + g;
        const double *f = F + 11 * p->seg;
        double m = INFINITY;
        for (int v = p->first; v < p->first + p->nslot; v++) {
            const double *q = SE + 4 * v;
            double ax = q[0] - f[4], ay = q[1] - f[5], bx = q[2] - f[4], by = q[3] - f[5];
            double b2 = shrink_b2(ax * f[0] + ay * f[1], ax * f[2] + ay * f[3], bx * f[0] + by * f[1], bx * f[2] + by * f[3], f[6]);
            if (b2 < m) m = b2;
        }
        if (m < bm[p->seg]) bm[p->seg] = m;
    }
    for (int s = 0; s < S; s++) bm[s] = fmax(sqrt(bm[s]), 1e-9);
    /* each pair's tangent half-plane at its closest point in the ellipse metric */
    for (int g = 0; g < G; g++) {
        Pair *p = pairs + g;
        const double *f = F + 11 * p->seg;
        double a = f[6], b = bm[p->seg], best = INFINITY, gx = 0, gy = 0;
        for (int v = p->first; v < p->first + p->nslot; v++) {
            const double *q = SE + 4 * v;
            double ax = q[0] - f[4], ay = q[1] - f[5], bx = q[2] - f[4], by = q[3] - f[5];
            double x0 = (ax * f[0] + ay * f[1]) / a, y0 = (ax * f[2] + ay * f[3]) / b;
            double x1 = (bx * f[0] + by * f[1]) / a, y1 = (bx * f[2] + by * f[3]) / b;
            double ex = x1 - x0, ey = y1 - y0, ee = ex * ex + ey * ey;
            double t = fmin(fmax(-(x0 * ex + y0 * ey) / ee, 0.0), 1.0);
            double cx = x0 + t * ex, cy = y0 + t * ey, d = hypot(cx, cy);
            if (d < best) { best = d; gx = cx; gy = cy; }
        }
        p->dist = best; p->gx = gx; p->gy = gy;
        double gxa = gx / a, gyb = gy / b;
        double nx = f[0] * gxa + f[2] * gyb, ny = f[1] * gxa + f[3] * gyb, nn = hypot(nx, ny);
        if (nn < 1e-15) { double sg = gy >= 0 ? 1.0 : -1.0; nx = f[2] * sg; ny = f[3] * sg; }
        else { nx /= nn; ny /= nn; }
        p->nx = nx; p->ny = ny;
    }
    free(bm);

    /* Liu's order per segment (nearest first, ties by pair order), then the greedy choice */
    for (int s = 0; s < S; s++) {
        int gs = 0;
        for (int g = 0; g < G; g++)
            if (pairs[g].seg == s) {
                int i = gs++; /* stable insertion by distance */
                while (i > 0 && pairs[order[i - 1]].dist > pairs[g].dist) { order[i] = order[i - 1]; i--; }
                order[i] = g;
            }
        if (!gs) continue;
        if (gs > cap) goto done;
        int k = 2;
        keep[0] = wp[2 * s]; keep[1] = wp[2 * s + 1]; keep[2] = wp[2 * s + 2]; keep[3] = wp[2 * s + 3];
        if (s == 0 && nbody > 0) { memcpy(keep + 4, body, 2 * nbody * sizeof(double)); k = 2 + nbody; }
        memset(alive, 1, gs);
        int cnt = 0;
        for (int i = 0; i < gs; i++) {
            if (!alive[i]) continue;
            const Pair *pi = pairs + order[i];
            double nx = pi->nx, ny = pi->ny;
            double oi = support(pi, SE, nx, ny);
            double reach = fmax(keep[0] * nx + keep[1] * ny, keep[2] * nx + keep[3] * ny) + r_keep;
            int need = reach > oi;
            if (s == 0 && nbody > 0) {
                double mb = -INFINITY;
                for (int a = 0; a < nbody; a++) mb = fmax(mb, body[2 * a] * nx + body[2 * a + 1] * ny);
                need |= mb + r_body > oi;
            }
            if (need) { /* the tangent half-plane cuts into the keep set: the separating one instead */
                double n2[2], o2;
                if (keep_separating(keep, k, pi, SE, n2, &o2)) { nx = n2[0]; ny = n2[1]; oi = o2; }
            }
            out_n[2 * (cap * s + cnt)] = nx;
            out_n[2 * (cap * s + cnt) + 1] = ny;
            out_b[cap * s + cnt] = oi - EPS_OFFSET;
            cnt++;
            alive[i] = 0;
            for (int j = i + 1; j < gs; j++)
                if (alive[j] && support(pairs + order[j], SE, nx, ny) >= oi - EPS_OFFSET) alive[j] = 0;
        }
        out_cnt[s] = cnt;
    }
    rc = 0;
done:
    free(pairs); free(SE); free(order); free(alive); free(Z); free(keep);
    return rc;
}
