"""Small dense linear algebra on lists, for the n-joint formulas of the paper.

Plain Python on purpose: for n = 2 it is several times faster than numpy inside a ``do_step``.
Vectors are lists of floats, matrices lists of rows.
"""
import math


def matvec(a, x):
    return [sum(aij * xj for aij, xj in zip(row, x)) for row in a]


def vecmat(x, a):
    """Row vector times matrix: x^T A."""
    n = len(a[0])
    return [sum(x[i] * a[i][j] for i in range(len(x))) for j in range(n)]


def matmul(a, b):
    bt = list(zip(*b))
    return [[sum(aik * bkj for aik, bkj in zip(row, col)) for col in bt] for row in a]


def add(x, y):
    return [xi + yi for xi, yi in zip(x, y)]


def sub(x, y):
    return [xi - yi for xi, yi in zip(x, y)]


def scale(c, x):
    return [c * xi for xi in x]


def dot(x, y):
    return sum(xi * yi for xi, yi in zip(x, y))


def norm(x):
    """Euclidean norm of a vector."""
    return math.sqrt(dot(x, x))


def frobenius(a):
    """Frobenius norm of a matrix (the matrix norm used in eqs. (26) and (30))."""
    return math.sqrt(sum(aij * aij for row in a for aij in row))


def identity(n):
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]


def solve(a, b):
    """Solve A x = b by Gaussian elimination with partial pivoting (A small and non-singular)."""
    n = len(b)
    m = [list(row) + [bi] for row, bi in zip(a, b)]
    for k in range(n):
        p = max(range(k, n), key=lambda i: abs(m[i][k]))
        if m[p][k] == 0.0:
            raise ZeroDivisionError("singular matrix")
        m[k], m[p] = m[p], m[k]
        for i in range(k + 1, n):
            f = m[i][k] / m[k][k]
            if f != 0.0:
                for j in range(k, n + 1):
                    m[i][j] -= f * m[k][j]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (m[i][n] - sum(m[i][j] * x[j] for j in range(i + 1, n))) / m[i][i]
    return x


def inverse(a):
    n = len(a)
    cols = [solve(a, e) for e in identity(n)]
    return [[cols[j][i] for j in range(n)] for i in range(n)]
