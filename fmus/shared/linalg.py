"""Small dense linear algebra on lists, for the n-joint formulas of the paper.

Plain Python on purpose: for n = 2 it is several times faster than numpy inside a ``do_step``.
Vectors are lists of floats, matrices lists of rows.

For n = 2, the arm's case, each function takes a written-out path that performs the same
floating-point operations in the same order as the general loop, so the results are the same
to the bit (tests/test_bit_identical.py): ``sum`` adds its terms to 0.0 from the left, hence
the ``0.0 +`` in front, and the elimination pivots exactly as ``solve`` does.  The written-out
paths take half the time of the loops, which matters because the plant solves M ddq = rhs
several times per step.
"""
import math


def matvec(a, x):
    if len(x) == 2:
        x0, x1 = x
        return [0.0 + row[0] * x0 + row[1] * x1 for row in a]
    return [sum(aij * xj for aij, xj in zip(row, x)) for row in a]


def vecmat(x, a):
    """Row vector times matrix: x^T A."""
    if len(x) == 2 and len(a[0]) == 2:
        (a00, a01), (a10, a11) = a
        return [0.0 + x[0] * a00 + x[1] * a10, 0.0 + x[0] * a01 + x[1] * a11]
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
    if len(x) == 2 and len(y) == 2:
        return 0.0 + x[0] * y[0] + x[1] * y[1]
    return sum(xi * yi for xi, yi in zip(x, y))


def norm(x):
    """Euclidean norm of a vector."""
    return math.sqrt(dot(x, x))


def frobenius(a):
    """Frobenius norm of a matrix (the default matrix norm of eqs. (26) and (30), R4)."""
    if len(a) == 2 and len(a[0]) == 2 and len(a[1]) == 2:
        (a00, a01), (a10, a11) = a
        return math.sqrt(0.0 + a00 * a00 + a01 * a01 + a10 * a10 + a11 * a11)
    return math.sqrt(sum(aij * aij for row in a for aij in row))


def spectral(a):
    """Spectral norm of a matrix: its largest singular value, sqrt(lambda_max(A A^T)) (eq. (26), R4).
    The matrix is scaled by its largest element first, so the squares neither overflow nor underflow."""
    big = max(abs(x) for row in a for x in row)
    if big == 0.0 or not math.isfinite(big):
        return big
    a = [[x / big for x in row] for row in a]
    if len(a) == 2 and len(a[0]) == 2 and len(a[1]) == 2:
        (a00, a01), (a10, a11) = a
        p, s, m = a00 * a00 + a01 * a01, a10 * a10 + a11 * a11, a00 * a10 + a01 * a11
        half = 0.5 * (p - s)
        return big * math.sqrt(0.5 * (p + s) + math.sqrt(half * half + m * m))
    return big * math.sqrt(max(0.0, max(symmetric_eigenvalues(matmul(a, transpose(a))))))


def transpose(a):
    return [list(col) for col in zip(*a)]


def symmetric_eigenvalues(b, sweeps=50):
    """Eigenvalues of a symmetric matrix by cyclic Jacobi rotations (small n)."""
    b = [list(row) for row in b]
    n = len(b)
    for _ in range(sweeps):
        off = sum(b[i][j] * b[i][j] for i in range(n) for j in range(n) if i != j)
        if off <= 1e-30 * (1.0 + sum(b[i][i] * b[i][i] for i in range(n))):
            break
        for i in range(n - 1):
            for j in range(i + 1, n):
                if b[i][j] == 0.0:
                    continue
                theta = 0.5 * math.atan2(2.0 * b[i][j], b[j][j] - b[i][i])
                c, s = math.cos(theta), math.sin(theta)
                for k in range(n):                  # columns i, j: B R
                    bki, bkj = b[k][i], b[k][j]
                    b[k][i], b[k][j] = c * bki - s * bkj, s * bki + c * bkj
                for k in range(n):                  # rows i, j: R^T B R
                    bik, bjk = b[i][k], b[j][k]
                    b[i][k], b[j][k] = c * bik - s * bjk, s * bik + c * bjk
    return [b[i][i] for i in range(n)]


def identity(n):
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]


def solve(a, b):
    """Solve A x = b by Gaussian elimination with partial pivoting (A small and non-singular)."""
    n = len(b)
    if n == 2:
        return _solve2(a, b)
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


def _solve2(a, b):
    """``solve`` for n = 2, written out: the same pivoting and the same operations."""
    (a00, a01), (a10, a11) = a
    b0, b1 = b
    if abs(a10) > abs(a00):                 # max() keeps the first row on a tie
        a00, a01, b0, a10, a11, b1 = a10, a11, b1, a00, a01, b0
    if a00 == 0.0:
        raise ZeroDivisionError("singular matrix")
    f = a10 / a00
    if f != 0.0:
        a11 -= f * a01
        b1 -= f * b0
    if a11 == 0.0:
        raise ZeroDivisionError("singular matrix")
    x1 = b1 / a11                           # b1 - sum(()) is b1 to the bit
    return [(b0 - (0.0 + a01 * x1)) / a00, x1]


def inverse(a):
    n = len(a)
    cols = [solve(a, e) for e in identity(n)]
    return [[cols[j][i] for j in range(n)] for i in range(n)]
