/* quadpack.c -- see quadpack.h.  QAGS / QAGI / epsilon algorithm / error-list
 * ordering after QUADPACK (Piessens et al. 1983); Brent's method as in scipy's brentq. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF /* no FMA contraction: the twins need plain IEEE operations */
#endif

#include "quadpack.h"

#include <math.h>

static const double UFLOW = 2.2250738585072014e-308; /* smallest normal double */
static const double OFLOW = 1.7976931348623157e+308; /* largest double */
static const double EPMACH = 2.220446049250313e-016; /* double epsilon */

/* ---- the Gauss-Kronrod rules ------------------------------------------------------ */

/* Kronrod abscissae and weights (21 points) and the weights of the embedded 10-point
 * Gauss rule, as tabulated in QUADPACK (dqk21) */
static const double K21_X[11] = {
    0.995657163025808080735527280689003, 0.973906528517171720077964012084452, 0.930157491355708226001207180059508,
    0.865063366688984510732096688423493, 0.780817726586416897063717578345042, 0.679409568299024406234327365114874,
    0.562757134668604683339000099272694, 0.433395394129247190799265943165784, 0.294392862701460198131126603103866,
    0.148874338981631210884826001129720, 0.000000000000000000000000000000000};
static const double K21_W[11] = {
    0.011694638867371874278064396062192, 0.032558162307964727478818972459390, 0.054755896574351996031381300244580,
    0.075039674810919952767043140916190, 0.093125454583697605535065465083366, 0.109387158802297641899210590325805,
    0.123491976262065851077958109831074, 0.134709217311473325928054001771707, 0.142775938577060080797094273138717,
    0.147739104901338491374841515972068, 0.149445554002916905664936468389821};
static const double G10_W[5] = {0.066671344308688137593568809893332, 0.149451349150580593145776339657697,
                                0.219086362515982043995534934228163, 0.269266719309996355091226921569469,
                                0.295524224714752870173892994651338};

/* 15-point Kronrod / 7-point Gauss (dqk15i); G7_W is zero at the Kronrod-only nodes */
static const double K15_X[8] = {0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
                                0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
                                0.586087235467691130294144838258730, 0.405845151377397166906606412076961,
                                0.207784955007898467600689403773245, 0.000000000000000000000000000000000};
static const double K15_W[8] = {0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
                                0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
                                0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
                                0.204432940075298892414161999234649, 0.209482141084727828012999174891714};
static const double G7_W[8] = {0.0, 0.129484966168869693270611432679082, 0.0, 0.279705391489276667901467771423780,
                               0.0, 0.381830050505118944950369775488975, 0.0, 0.417959183673469387755102040816327};

typedef struct {
    QuadFunction f;
    void *ctx;
    int infinite; /* 0: plain [a, b]; else the map x = boun + dinf (1 - t) / t of QAGI */
    double boun;
    int inf;
} Integrand;

/* the error estimate both rules share */
static double rule_error(double resk, double resg, double hlgth, double resabs, double resasc) {
    double abserr = fabs((resk - resg) * hlgth);
    if (resasc != 0.0 && abserr != 0.0) abserr = resasc * fmin(1.0, pow(200.0 * abserr / resasc, 1.5));
    if (resabs > UFLOW / (50.0 * EPMACH)) abserr = fmax(EPMACH * 50.0 * resabs, abserr);
    return abserr;
}

static void rule21(const Integrand *g, double a, double b, double *result, double *abserr, double *resabs,
                   double *resasc) {
    double centr = 0.5 * (a + b), hlgth = 0.5 * (b - a), dhlgth = fabs(hlgth);
    double fv1[10], fv2[10], fc, resg = 0.0, resk, reskh, sabs, sasc;
    int j;
    fc = g->f(centr, g->ctx);
    resk = K21_W[10] * fc;
    sabs = fabs(resk);
    for (j = 0; j < 5; j++) { /* the Gauss nodes (odd Kronrod indices) */
        int i = 2 * j + 1;
        double absc = hlgth * K21_X[i];
        double f1 = g->f(centr - absc, g->ctx), f2 = g->f(centr + absc, g->ctx), fsum;
        fv1[i] = f1;
        fv2[i] = f2;
        fsum = f1 + f2;
        resg = resg + G10_W[j] * fsum;
        resk = resk + K21_W[i] * fsum;
        sabs = sabs + K21_W[i] * (fabs(f1) + fabs(f2));
    }
    for (j = 0; j < 5; j++) { /* the Kronrod-only nodes */
        int i = 2 * j;
        double absc = hlgth * K21_X[i];
        double f1 = g->f(centr - absc, g->ctx), f2 = g->f(centr + absc, g->ctx), fsum;
        fv1[i] = f1;
        fv2[i] = f2;
        fsum = f1 + f2;
        resk = resk + K21_W[i] * fsum;
        sabs = sabs + K21_W[i] * (fabs(f1) + fabs(f2));
    }
    reskh = resk * 0.5;
    sasc = K21_W[10] * fabs(fc - reskh);
    for (j = 0; j < 10; j++) sasc = sasc + K21_W[j] * (fabs(fv1[j] - reskh) + fabs(fv2[j] - reskh));
    *result = resk * hlgth;
    sabs = sabs * dhlgth;
    sasc = sasc * dhlgth;
    *resabs = sabs;
    *resasc = sasc;
    *abserr = rule_error(resk, resg, hlgth, sabs, sasc);
}

/* f at the image of t in (0, 1], divided by t^2 (both signs for inf = 2) */
static double mapped(const Integrand *g, double dinf, double t) {
    double x = g->boun + dinf * (1.0 - t) / t;
    double v = g->f(x, g->ctx);
    if (g->inf == 2) v = v + g->f(-x, g->ctx);
    return (v / t) / t;
}

static void rule15i(const Integrand *g, double a, double b, double *result, double *abserr, double *resabs,
                    double *resasc) {
    double dinf = (double)(g->inf > 1 ? 1 : g->inf);
    double centr = 0.5 * (a + b), hlgth = 0.5 * (b - a);
    double fv1[7], fv2[7], fc, resg, resk, reskh, sabs, sasc;
    int j;
    fc = mapped(g, dinf, centr);
    resg = fc * G7_W[7];
    resk = fc * K15_W[7];
    sabs = fabs(resk);
    for (j = 0; j < 7; j++) {
        double absc = hlgth * K15_X[j];
        double f1 = mapped(g, dinf, centr - absc), f2 = mapped(g, dinf, centr + absc), fsum;
        fv1[j] = f1;
        fv2[j] = f2;
        fsum = f1 + f2;
        resg = resg + G7_W[j] * fsum;
        resk = resk + K15_W[j] * fsum;
        sabs = sabs + K15_W[j] * (fabs(f1) + fabs(f2));
    }
    reskh = resk * 0.5;
    sasc = K15_W[7] * fabs(fc - reskh);
    for (j = 0; j < 7; j++) sasc = sasc + K15_W[j] * (fabs(fv1[j] - reskh) + fabs(fv2[j] - reskh));
    *result = resk * hlgth;
    sabs = sabs * hlgth;
    sasc = sasc * hlgth;
    *resabs = sabs;
    *resasc = sasc;
    *abserr = rule_error(resk, resg, hlgth, sabs, sasc);
}

static void apply_rule(const Integrand *g, double a, double b, double *r, double *e, double *ra, double *rs) {
    if (g->infinite) rule15i(g, a, b, r, e, ra, rs);
    else rule21(g, a, b, r, e, ra, rs);
}

/* ---- error-list ordering (dqpsrt) ------------------------------------------------ */

/* keep iord[0..] the subintervals by decreasing error; last = number of intervals */
static void order_errors(int limit, int last, int *maxerr, double *ermax, const double *elist, int *iord,
                         int *nrmax) {
    int i, j, k, jbnd, jupbn, ibeg;
    double errmin, errmax;
    if (last <= 2) {
        iord[0] = 0;
        iord[1] = 1;
        *maxerr = iord[*nrmax];
        *ermax = elist[*maxerr];
        return;
    }
    errmax = elist[*maxerr];
    while (*nrmax > 0 && errmax > elist[iord[*nrmax - 1]]) {
        iord[*nrmax] = iord[*nrmax - 1];
        *nrmax -= 1;
    }
    jupbn = (last > limit / 2 + 2) ? limit - last + 2 : last - 1;
    errmin = elist[last - 1];
    jbnd = jupbn - 1;
    ibeg = *nrmax + 1;
    for (i = ibeg; i <= jbnd; i++) {
        if (errmax >= elist[iord[i]]) {
            /* insert errmax at i - 1, then errmin from the bottom up */
            iord[i - 1] = *maxerr;
            k = jbnd;
            for (j = i; j <= jbnd; j++) {
                if (errmin < elist[iord[k]]) break;
                iord[k + 1] = iord[k];
                k--;
            }
            if (errmin < elist[iord[k]]) iord[k + 1] = last - 1;
            else iord[i] = last - 1;
            *maxerr = iord[*nrmax];
            *ermax = elist[*maxerr];
            return;
        }
        iord[i - 1] = iord[i];
    }
    iord[jbnd] = *maxerr;
    iord[jupbn] = last - 1;
    *maxerr = iord[*nrmax];
    *ermax = elist[*maxerr];
}

/* ---- Wynn's epsilon algorithm (dqelg) -------------------------------------------- */

static void epsilon_extrapolate(int *n, double *epstab, double *result, double *abserr, double *res3la, int *nres) {
    const int limexp = 49;
    int i, k1, newelm, start_n = *n, shift, odd;
    *nres += 1;
    *abserr = OFLOW;
    *result = epstab[*n];
    if (*n < 2) {
        *abserr = fmax(*abserr, 5.0 * EPMACH * fabs(*result));
        return;
    }
    epstab[*n + 2] = epstab[*n];
    newelm = *n / 2;
    epstab[*n] = OFLOW;
    k1 = *n;
    for (i = 0; i < newelm; i++) {
        double res = epstab[k1 + 2], e0 = epstab[k1 - 2], e1 = epstab[k1 - 1], e2 = res, e3;
        double e1abs = fabs(e1), delta1, delta2 = e2 - e1, delta3 = e1 - e0;
        double err1, err2 = fabs(delta2), err3 = fabs(delta3);
        double tol1, tol2 = fmax(fabs(e2), e1abs) * EPMACH, tol3 = fmax(e1abs, fabs(e0)) * EPMACH;
        double ss, epsinf, error;
        if (!(err2 > tol2 || err3 > tol3)) {
            /* e0, e1, e2 equal to within machine accuracy: convergence */
            *result = res;
            *abserr = err2 + err3;
            *abserr = fmax(*abserr, 5.0 * EPMACH * fabs(*result));
            return;
        }
        e3 = epstab[k1];
        epstab[k1] = e1;
        delta1 = e1 - e3;
        err1 = fabs(delta1);
        tol1 = fmax(e1abs, fabs(e3)) * EPMACH;
        if (err1 <= tol1 || err2 <= tol2 || err3 <= tol3) {
            *n = i + i;
            break;
        }
        ss = 1.0 / delta1 + 1.0 / delta2 - 1.0 / delta3;
        epsinf = fabs(ss * e1);
        if (!(epsinf > 1e-4)) {
            *n = i + i;
            break;
        }
        res = e1 + 1.0 / ss;
        epstab[k1] = res;
        k1 -= 2;
        error = err2 + fabs(res - e2) + err3;
        if (!(error > *abserr)) {
            *abserr = error;
            *result = res;
        }
    }
    if (*n == limexp) *n = 2 * (limexp / 2);
    odd = start_n % 2;
    for (i = 0; i <= newelm; i++) epstab[2 * i + odd] = epstab[2 * i + 2 + odd];
    if (*n != start_n) {
        shift = start_n - *n;
        for (i = 0; i <= *n; i++) epstab[i] = epstab[shift + i];
    }
    if (*nres < 4) {
        res3la[*nres - 1] = *result;
        *abserr = OFLOW;
    } else {
        *abserr = fabs(*result - res3la[2]) + fabs(*result - res3la[1]) + fabs(*result - res3la[0]);
        res3la[0] = res3la[1];
        res3la[1] = res3la[2];
        res3la[2] = *result;
    }
    *abserr = fmax(*abserr, 5.0 * EPMACH * fabs(*result));
}

/* ---- the globally adaptive driver of QAGS / QAGI --------------------------------- */

static double adaptive(const Integrand *g, double a, double b, double epsabs, double epsrel, int limit,
                       double *abserr_out, int *ier_out) {
    double alist[QUAD_LIMIT_MAX], blist[QUAD_LIMIT_MAX], rlist[QUAD_LIMIT_MAX], elist[QUAD_LIMIT_MAX];
    int iord[QUAD_LIMIT_MAX];
    double rlist2[52], res3la[3];
    double result = 0.0, abserr = 0.0, defabs, resabs, dres, errbnd, errmax, area, errsum, small = 0.0;
    double erlarg = 0.0, ertest = 0.0, correc = 0.0, erlast, a1, a2, b1, b2, area1, area2, area12;
    double error1, error2, error12, defab1, defab2, reseps, abseps;
    int ier = 0, ierror = 0, last, maxerr, nrmax, nres, numrl2, ktmin, extrap, noext;
    int iroff1, iroff2, iroff3, ksgn, L, k, jupbnd;

    if (limit > QUAD_LIMIT_MAX) limit = QUAD_LIMIT_MAX;
    if (limit < 1) limit = 1;
    alist[0] = a;
    blist[0] = b;
    rlist[0] = 0.0;
    elist[0] = 0.0;
    iord[0] = 0;
    if (epsabs <= 0.0 && epsrel < fmax(50.0 * EPMACH, 0.5e-28)) {
        *ier_out = 6;
        *abserr_out = 0.0;
        return 0.0;
    }
    apply_rule(g, a, b, &result, &abserr, &defabs, &resabs);
    dres = fabs(result);
    errbnd = fmax(epsabs, epsrel * dres);
    last = 1;
    rlist[0] = result;
    elist[0] = abserr;
    iord[0] = 0;
    if (abserr <= 100.0 * EPMACH * defabs && abserr > errbnd) ier = 2;
    if (limit == 1) ier = 1;
    if (ier != 0 || (abserr <= errbnd && abserr != resabs) || abserr == 0.0) goto finish;

    rlist2[0] = result;
    errmax = abserr;
    maxerr = 0;
    area = result;
    errsum = abserr;
    abserr = OFLOW;
    nrmax = 0;
    nres = 0;
    numrl2 = 1;
    ktmin = 0;
    extrap = 0;
    noext = 0;
    iroff1 = iroff2 = iroff3 = 0;
    if (g->infinite) ksgn = dres > (1.0 - 50.0 * EPMACH) * defabs ? 1 : -1;
    else ksgn = dres >= (1.0 - 50.0 * EPMACH) * defabs ? 1 : -1;

    for (L = 1; L < limit; L++) {
        last = L + 1;
        /* bisect the subinterval with the largest error estimate */
        a1 = alist[maxerr];
        b1 = 0.5 * (alist[maxerr] + blist[maxerr]);
        a2 = b1;
        b2 = blist[maxerr];
        erlast = errmax;
        apply_rule(g, a1, b1, &area1, &error1, &resabs, &defab1);
        apply_rule(g, a2, b2, &area2, &error2, &resabs, &defab2);
        area12 = area1 + area2;
        error12 = error1 + error2;
        errsum = errsum + error12 - errmax;
        area = area + area12 - rlist[maxerr];
        if (defab1 != error1 && defab2 != error2) {
            if (!(fabs(rlist[maxerr] - area12) > 1.0e-5 * fabs(area12) || error12 < 0.99 * errmax)) {
                if (extrap) iroff2++;
                else iroff1++;
            }
            if (L > 9 && error12 > errmax) iroff3++;
        }
        rlist[maxerr] = area1;
        rlist[L] = area2;
        errbnd = fmax(epsabs, epsrel * fabs(area));
        if (iroff1 + iroff2 >= 10 || iroff3 >= 20) ier = 2;
        if (iroff2 >= 5) ierror = 3;
        if (last == limit) ier = 1;
        if (fmax(fabs(a1), fabs(b2)) <= (1.0 + 100.0 * EPMACH) * (fabs(a2) + 1000.0 * UFLOW)) ier = 4;
        if (!(error2 > error1)) {
            alist[L] = a2;
            blist[maxerr] = b1;
            blist[L] = b2;
            elist[maxerr] = error1;
            elist[L] = error2;
        } else {
            alist[maxerr] = a2;
            alist[L] = a1;
            blist[L] = b1;
            rlist[maxerr] = area2;
            rlist[L] = area1;
            elist[maxerr] = error2;
            elist[L] = error1;
        }
        order_errors(limit, last, &maxerr, &errmax, elist, iord, &nrmax);
        if (errsum <= errbnd) goto sum_up;
        if (ier != 0) break;
        if (L == 1) {
            small = fabs(b - a) * 0.375;
            erlarg = errsum;
            ertest = errbnd;
            rlist2[1] = area;
            continue;
        }
        if (noext) continue;
        erlarg = erlarg - erlast;
        if (fabs(b1 - a1) > small) erlarg = erlarg + error12;
        if (!extrap) {
            /* test whether the interval to be bisected next is the smallest interval */
            if (fabs(blist[maxerr] - alist[maxerr]) > small) continue;
            extrap = 1;
            nrmax = 1;
        }
        if (ierror != 3 && erlarg > ertest) {
            /* the smallest interval has the largest error: before bisecting, bisect the
             * large intervals first */
            int found_large = 0;
            jupbnd = (last > 2 + limit / 2) ? limit + 3 - last : last;
            for (k = nrmax; k < jupbnd; k++) {
                maxerr = iord[nrmax];
                errmax = elist[maxerr];
                if (fabs(blist[maxerr] - alist[maxerr]) > small) {
                    found_large = 1;
                    break;
                }
                nrmax++;
            }
            if (found_large) continue;
        }
        /* extrapolate */
        numrl2++;
        rlist2[numrl2] = area;
        epsilon_extrapolate(&numrl2, rlist2, &reseps, &abseps, res3la, &nres);
        ktmin += 1;
        if (ktmin > 5 && abserr < 1.0e-3 * errsum) ier = 5;
        if (abseps < abserr) {
            ktmin = 0;
            abserr = abseps;
            result = reseps;
            correc = erlarg;
            ertest = fmax(epsabs, epsrel * fabs(reseps));
            if (abserr <= ertest) break;
        }
        if (numrl2 == 0) noext = 1;
        if (ier == 5) break;
        maxerr = iord[0];
        errmax = elist[maxerr];
        nrmax = 0;
        extrap = 0;
        small = small * 0.5;
        erlarg = errsum;
    }

    /* set the final result and error estimate */
    if (abserr == OFLOW) goto sum_up;
    if (ier + ierror != 0) {
        if (ierror == 3) abserr = abserr + correc;
        if (ier == 0) ier = 3;
        if (result != 0.0 && area != 0.0) {
            if (abserr / fabs(result) > errsum / fabs(area)) goto sum_up;
        } else {
            if (abserr > errsum) goto sum_up;
            if (area == 0.0) goto finish_adjust;
        }
    }
    if (ksgn == -1 && fmax(fabs(result), fabs(area)) <= defabs * 0.01) goto finish_adjust;
    if (0.01 > result / area || result / area > 100.0 || errsum > fabs(area)) ier = 6;
    goto finish_adjust;

sum_up:
    result = 0.0;
    for (k = 0; k < last; k++) result = result + rlist[k];
    abserr = errsum;
finish_adjust:
    if (ier > 2) ier -= 1;
finish:
    *abserr_out = abserr;
    *ier_out = ier;
    return result;
}

double quad_qags(QuadFunction f, void *ctx, double a, double b, double epsabs, double epsrel, int limit,
                 double *abserr, int *ier) {
    Integrand g;
    double e;
    int i;
    g.f = f;
    g.ctx = ctx;
    g.infinite = 0;
    g.boun = 0.0;
    g.inf = 0;
    if (a == b) { /* scipy's quad shortcut */
        if (abserr) *abserr = 0.0;
        if (ier) *ier = 0;
        return 0.0;
    }
    {
        double r = adaptive(&g, a, b, epsabs, epsrel, limit, &e, &i);
        if (abserr) *abserr = e;
        if (ier) *ier = i;
        return r;
    }
}

double quad_qagi(QuadFunction f, void *ctx, double bound, int inf, double epsabs, double epsrel, int limit,
                 double *abserr, int *ier) {
    Integrand g;
    double e, r;
    int i;
    g.f = f;
    g.ctx = ctx;
    g.infinite = 1;
    g.boun = inf == 2 ? 0.0 : bound;
    g.inf = inf;
    r = adaptive(&g, 0.0, 1.0, epsabs, epsrel, limit, &e, &i);
    if (abserr) *abserr = e;
    if (ier) *ier = i;
    return r;
}

/* ---- Brent's method, the variant of scipy.optimize.brentq ------------------------ */

int brentq(QuadFunction f, void *ctx, double xa, double xb, double xtol, double rtol, int iter, double *root) {
    double xpre = xa, xcur = xb, xblk = 0.0, fpre, fcur, fblk = 0.0, spre = 0.0, scur = 0.0, sbis;
    double delta, stry, dpre, dblk;
    int i;
    fpre = f(xpre, ctx);
    fcur = f(xcur, ctx);
    if (fpre == 0) {
        *root = xpre;
        return 0;
    }
    if (fcur == 0) {
        *root = xcur;
        return 0;
    }
    if (signbit(fpre) == signbit(fcur)) {
        *root = 0.0;
        return -1;
    }
    for (i = 0; i < iter; i++) {
        if (fpre != 0 && fcur != 0 && signbit(fpre) != signbit(fcur)) {
            xblk = xpre;
            fblk = fpre;
            spre = scur = xcur - xpre;
        }
        if (fabs(fblk) < fabs(fcur)) {
            xpre = xcur;
            xcur = xblk;
            xblk = xpre;
            fpre = fcur;
            fcur = fblk;
            fblk = fpre;
        }
        delta = (xtol + rtol * fabs(xcur)) / 2;
        sbis = (xblk - xcur) / 2;
        if (fcur == 0 || fabs(sbis) < delta) {
            *root = xcur;
            return 0;
        }
        if (fabs(spre) > delta && fabs(fcur) < fabs(fpre)) {
            if (xpre == xblk) {
                stry = -fcur * (xcur - xpre) / (fcur - fpre); /* secant */
            } else {                                          /* inverse quadratic */
                dpre = (fpre - fcur) / (xpre - xcur);
                dblk = (fblk - fcur) / (xblk - xcur);
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
            }
            if (2 * fabs(stry) < fmin(fabs(spre), 3 * fabs(sbis) - delta)) {
                spre = scur;
                scur = stry;
            } else {
                spre = sbis;
                scur = sbis;
            }
        } else {
            spre = sbis;
            scur = sbis;
        }
        xpre = xcur;
        fpre = fcur;
        if (fabs(scur) > delta) xcur += scur;
        else xcur += (sbis > 0 ? delta : -delta);
        fcur = f(xcur, ctx);
    }
    *root = xcur;
    return -2;
}
