"""Truncated bivariate Taylor series ("jets"): exact derivatives of expressions in (u, v).

A ``Jet`` of order K holds the coefficients c[i, j] = d^(i+j) f / du^i dv^j / (i! j!) for
i + j <= K of a function f of the patch parameters at a point, for many points at once (c has shape
(K+1, K+1, *points)). Sums, products, quotients and square roots of jets are the jets of the sums,
products, ... of the functions, so an expression built from the exact series of a rational Bezier
patch (``bezier.homogeneous_taylor``) has its derivatives to order K exact up to round-off: the
reflection map's gradient and Hessian (reflection.py) come from the surface's derivatives, never
from finite differences.

Vectors are tuples of three scalar jets (``dot``, ``cross``, ``norm``).
"""
import math

import numpy as np


class Jet:
    __array_priority__ = 100  # numpy scalars and arrays defer to Jet's operators

    def __init__(self, c, order=None):
        self.c = np.asarray(c, dtype=np.float64)
        self.order = self.c.shape[0] - 1 if order is None else order

    @staticmethod
    def constant(value, order, shape=None):
        value = np.asarray(value, dtype=np.float64)
        shape = value.shape if shape is None else shape
        c = np.zeros((order + 1, order + 1) + tuple(shape))
        c[0, 0] = value
        return Jet(c, order)

    @property
    def value(self):
        return self.c[0, 0]

    def derivative(self, i, j):
        """d^(i+j) f / du^i dv^j at the points."""
        return self.c[i, j] * (math.factorial(i) * math.factorial(j))

    def truncated(self, order):
        return self if order == self.order else Jet(self.c[:order + 1, :order + 1], order)

    def du(self):
        """The jet of df/du (one order less)."""
        k = self.order
        c = np.zeros((k, k) + self.c.shape[2:])
        for i in range(k):
            for j in range(k - i):
                c[i, j] = (i + 1) * self.c[i + 1, j]
        return Jet(c, k - 1)

    def dv(self):
        k = self.order
        c = np.zeros((k, k) + self.c.shape[2:])
        for i in range(k):
            for j in range(k - i):
                c[i, j] = (j + 1) * self.c[i, j + 1]
        return Jet(c, k - 1)

    def _pair(self, other):
        if isinstance(other, Jet):
            k = min(self.order, other.order)
            return self.truncated(k), other.truncated(k)
        return self, Jet.constant(other, self.order, np.broadcast(self.value, other).shape)

    def __add__(self, other):
        if not isinstance(other, Jet) and np.shape(other) in ((), self.value.shape):
            c = self.c.copy()  # a constant changes the value alone
            c[0, 0] += other
            return Jet(c, self.order)
        a, b = self._pair(other)
        return Jet(a.c + b.c, a.order)

    __radd__ = __add__

    def __neg__(self):
        return Jet(-self.c, self.order)

    def __sub__(self, other):
        return self + (-other)

    def __rsub__(self, other):
        return (-self) + other

    def __mul__(self, other):
        if not isinstance(other, Jet):
            return Jet(self.c * np.asarray(other, dtype=np.float64), self.order)
        a, b = self._pair(other)
        k = a.order
        if k == 0:  # values only (a render's stripe channel): the product table's one term
            return Jet(a.c * b.c, 0)
        p, q, r, s, gather = _product_table(k)
        terms = a.c[p, q] * b.c[r, s]  # every product a[p, q] b[i - p, j - q], i + j <= k
        shape = terms.shape[1:]
        c = (gather @ terms.reshape(len(p), -1)).reshape((k + 1, k + 1) + shape)
        return Jet(c, k)

    __rmul__ = __mul__

    def _series(self, coefficients):
        """f(a0 + d) = sum_k coefficients[k] d^k, d the jet without its constant term (d^(K+1)
        vanishes at order K, so the sum is exact to the order)."""
        d = Jet(self.c.copy(), self.order)
        d.c[0, 0] = 0.0
        out = Jet.constant(coefficients[self.order], self.order, self.value.shape)
        for k in range(self.order - 1, -1, -1):  # Horner
            out = out * d + coefficients[k]
        return out

    def reciprocal(self):
        a0 = self.value
        with np.errstate(divide="ignore", invalid="ignore"):
            return self._series([(-1.0) ** k / a0 ** (k + 1) for k in range(self.order + 1)])

    def __truediv__(self, other):
        if isinstance(other, Jet):
            return self * other.reciprocal()
        return self * (1.0 / np.asarray(other, dtype=np.float64))

    def __rtruediv__(self, other):
        return self.reciprocal() * other

    def sqrt(self):
        a0 = self.value
        # binom(1/2, k) a0^(1/2 - k)
        coef, b = [], 1.0
        with np.errstate(divide="ignore", invalid="ignore"):
            for k in range(self.order + 1):
                coef.append(b * np.sqrt(a0) / a0 ** k)
                b *= (0.5 - k) / (k + 1)
        return self._series(coef)


_PRODUCTS = {}


def _product_table(k):
    """The Cauchy product of two order-k series, c[i, j] = sum a[p, q] b[i - p, j - q] over
    p <= i, q <= j, i + j <= k, as index arrays (p, q, i - p, j - q) of its terms and the 0/1
    matrix that sums each (i, j)'s terms: one gather, one product and one matrix product instead
    of a Python loop per term."""
    if k not in _PRODUCTS:
        rows = [(i, j, p, q) for i in range(k + 1) for j in range(k + 1 - i)
                for p in range(i + 1) for q in range(j + 1)]
        i, j, p, q = (np.array(x) for x in zip(*rows))
        gather = np.zeros(((k + 1) * (k + 1), len(rows)))
        gather[i * (k + 1) + j, np.arange(len(rows))] = 1.0
        _PRODUCTS[k] = (p, q, i - p, j - q, gather)
    return _PRODUCTS[k]


def vector(c, order=None):
    """A 3-vector of jets from coefficients (K+1, K+1, *points, 3)."""
    return tuple(Jet(c[..., i], order) for i in range(3))


def constant_vector(v, order, shape):
    v = np.broadcast_to(np.asarray(v, dtype=np.float64), tuple(shape) + (3,))
    return tuple(Jet.constant(v[..., i], order) for i in range(3))


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def scale(s, a):
    return tuple(s * x for x in a)


def add(a, b):
    return tuple(x + y for x, y in zip(a, b))


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def unit(a):
    return scale(dot(a, a).sqrt().reciprocal(), a)


def values(a):
    """The points' values of a vector jet: (*points, 3)."""
    return np.stack([x.value for x in a], axis=-1)


def derivatives(a, i, j):
    """d^(i+j)/du^i dv^j of a vector jet at the points: (*points, 3)."""
    return np.stack([x.derivative(i, j) for x in a], axis=-1)
