"""Stiffness estimators written in Python, as a lab would: the tests name them
`py:lab_estimators:wls` (this folder on PYTHONPATH) and hand them to supple.fit."""

import numpy as np


def wls(data, ridge=0.0):
    """Eq. (5) by weighted least squares, then Eq. (6) (the nearest symmetric PSD matrix):
    what the built-in `wls-higham` computes, in NumPy."""
    h = data.weights[:, None]
    d, f = data.offsets, data.forces
    dd = (h * d).T @ d + ridge * np.eye(3)
    df = (h * d).T @ f
    k = np.linalg.solve(dd, df).T
    b = (k + k.T) / 2
    w, v = np.linalg.eigh(b)
    return v @ np.diag(np.abs(w)) @ v.T / 2 + b / 2


def negative(data):
    """Not positive semi-definite: refused by the contract."""
    return -np.eye(3) * 100.0


def asymmetric(data):
    return np.array([[100.0, 50.0, 0.0], [0.0, 100.0, 0.0], [0.0, 0.0, 100.0]])


def not_a_number(data):
    k = np.eye(3) * 100.0
    k[1, 1] = np.nan
    return k


def wrong_shape(data):
    return np.eye(2)


def raises(data):
    raise ValueError(f"no stiffness for component {data.component}")


def stiff(data):
    return np.eye(3) * 9000.0


def returns_none(data):
    """Forgot to return."""
