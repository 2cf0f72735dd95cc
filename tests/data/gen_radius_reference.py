#!/usr/bin/env python3
"""High-precision reference values for the progressive photon mapping radius
schedule (Knaus & Zwicker 2011), written to radius_reference.tsv beside this
script.  Columns (tab separated, header `alpha  i  R  V  E`):

  R(i, a) = prod_{k=1}^{i-1} (k+a)/k / i = Gamma(i+a) / (Gamma(1+a) Gamma(i+1))
            (Eq. 16: r_i^2 = r_1^2 R(i))
  V(N, a) = (1/N^2) sum_{i=1}^N 1/R(i, a)   (Eq. 13, relative variance of the average)
  E(N, a) = (1/N)   sum_{i=1}^N R(i, a)     (Eq. 18, relative expected average error)

with N = i.  alpha is printed as repr() of the Python float used, and every value
is computed from that exact binary value (mpf(float_alpha)), mp.dps = 50, printed
with 25 significant digits.  0.999999 and 1 - 1e-6 are the same double, so that
alpha appears once.

V and E do not use the telescoping closed forms of the sums, so they can check
one: for N <= 10^4 the terms are summed directly; for larger N the terms i < 10^4
are summed directly and the rest by Euler-Maclaurin (mpmath.sumem, numerical
endpoint derivatives, the integral by quadrature in t = ln x).  In a scratch
check this agreed with the closed forms to better than 1e-46 relative for
N = 10^6, 10^9 and 10^15.

Rerun (needs mpmath; takes about a minute):  python3 tests/data/gen_radius_reference.py
"""
import os
from mpmath import mp, mpf, gammaprod, quad, sumem, exp, log, linspace, nstr

mp.dps = 50
ALPHAS = [1e-6, 0.01, 0.3, 0.5, 2 / 3, 0.7, 0.9, 0.999999, 1 - 1e-6]
NS = [1, 2, 3, 4, 10, 100, 1000, 10**6, 10**9, 10**12, 10**15]
DIRECT = 10**4  # largest N summed term by term


def R(x, a):
    return gammaprod([x + a], [1 + a, x + 1])


def em_sum(f, m, n):
    """sum_{i=m}^{n} f(i) by Euler-Maclaurin."""
    pts = linspace(log(m), log(n), max(2, int(log(mpf(n) / m)) + 2))
    integral = quad(lambda t: f(exp(t)) * exp(t), pts)
    return sumem(f, [m, n], integral=integral)


def rows(alpha):
    a = mpf(alpha)
    partial = {}  # N -> (sum R, sum 1/R) over i = 1..N, for N <= DIRECT
    r, sr, si = mpf(1), mpf(0), mpf(0)
    for i in range(1, DIRECT + 1):
        sr, si = sr + r, si + 1 / r
        if i in NS or i == DIRECT - 1:
            partial[i] = (sr, si)
        r = r * (i + a) / (i + 1)
    for n in NS:
        if n <= DIRECT:
            sr, si = partial[n]
        else:
            sr, si = partial[DIRECT - 1]
            sr += em_sum(lambda x: R(x, a), DIRECT, n)
            si += em_sum(lambda x: 1 / R(x, a), DIRECT, n)
        yield [repr(float(alpha)), str(n)] + [nstr(v, 25) for v in (R(n, a), si / n**2, sr / n)]


def main():
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "radius_reference.tsv")
    lines = ["alpha\ti\tR\tV\tE"]
    for alpha in dict.fromkeys(ALPHAS):  # drops the duplicate double, keeps order
        lines += ["\t".join(row) for row in rows(alpha)]
    with open(out + ".tmp", "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(out + ".tmp", out)


if __name__ == "__main__":
    main()
