"""SE(3) and se(3) operations with the GVS conventions.

Twists are ordered [angular; linear] (the paper's screw inertia rho*diag(Jx, Jy, Jz, A, A, A)),
ad_xi = [[w^, 0], [v^, w^]], Ad_g = [[R, 0], [p^ R, R]] and the coadjoint ad*_xi = -ad_xi^T.
The tangent operator T(Omega) maps the rate of a Magnus increment to the body twist it causes:
exp(Omega^)^-1 d/dt exp(Omega^) = (T(Omega) dOmega/dt)^ with T = sum_k (-ad_Omega)^k / (k+1)!.
"""

from __future__ import annotations

import numpy as np

# Below this rotation angle the closed-form coefficients lose digits to cancellation; their
# Taylor series (exact to theta^10) is used instead. Both agree to ~1e-12 at the switch.
SERIES_SWITCH = 0.25


def hat3(w: np.ndarray) -> np.ndarray:
    """Skew matrix w^ with w^ u = w x u."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def vee3(W: np.ndarray) -> np.ndarray:
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def hat6(xi: np.ndarray) -> np.ndarray:
    """4x4 matrix of the twist xi = [w; v] (the hat of Eq. (2): g' = g xi^)."""
    out = np.zeros((4, 4))
    out[:3, :3] = hat3(xi[:3])
    out[:3, 3] = xi[3:]
    return out


def vee6(X: np.ndarray) -> np.ndarray:
    return np.concatenate([vee3(X[:3, :3]), X[:3, 3]])


def ad(xi: np.ndarray) -> np.ndarray:
    """Adjoint of se(3): ad_xi = [[w^, 0], [v^, w^]]."""
    out = np.zeros((6, 6))
    W = hat3(xi[:3])
    out[:3, :3] = W
    out[3:, 3:] = W
    out[3:, :3] = hat3(xi[3:])
    return out


def coad(xi: np.ndarray) -> np.ndarray:
    """Coadjoint ad*_xi = -ad_xi^T."""
    return -ad(xi).T


def abar(mu: np.ndarray) -> np.ndarray:
    """Skew operator of a momentum mu = [mu_w; mu_v] with Abar(mu) eta = -ad*_eta mu.

    Abar(mu) = [[mu_w^, mu_v^], [mu_v^, 0]]. Replacing ad*_eta M by -Abar(M eta) in the
    Coriolis matrix keeps C qdot unchanged and makes Mdot - 2C skew-symmetric (Lemma 2).
    """
    out = np.zeros((6, 6))
    Mw = hat3(mu[:3])
    Mv = hat3(mu[3:])
    out[:3, :3] = Mw
    out[:3, 3:] = Mv
    out[3:, :3] = Mv
    return out


def Ad(g: np.ndarray) -> np.ndarray:
    """Adjoint of g in SE(3): Ad_g = [[R, 0], [p^ R, R]]."""
    R = g[:3, :3]
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    out[3:, :3] = hat3(g[:3, 3]) @ R
    return out


def Ad_inv(g: np.ndarray) -> np.ndarray:
    """Ad_{g^-1} = [[R^T, 0], [-R^T p^, R^T]]."""
    Rt = g[:3, :3].T
    out = np.zeros((6, 6))
    out[:3, :3] = Rt
    out[3:, 3:] = Rt
    out[3:, :3] = -Rt @ hat3(g[:3, 3])
    return out


def inv(g: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    Rt = g[:3, :3].T
    out[:3, :3] = Rt
    out[:3, 3] = -Rt @ g[:3, 3]
    return out


def _exp_coefficients(theta: float) -> tuple[float, float, float]:
    """a, b, c with exp(w^) = I + a w^ + b w^2 and V = I + b w^ + c w^2 (translation part)."""
    if theta < SERIES_SWITCH:
        t2 = theta * theta
        a = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0)))
        b = 0.5 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0 * (1.0 - t2 / 90.0))))
        c = (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0 * (1.0 - t2 / 110.0)))) / 6.0
        return a, b, c
    s, co = np.sin(theta), np.cos(theta)
    return s / theta, (1.0 - co) / theta**2, (theta - s) / theta**3


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """exp(xi^) in SE(3) (Rodrigues for the rotation, V for the translation)."""
    w = xi[:3]
    theta = float(np.sqrt(w @ w))
    a, b, c = _exp_coefficients(theta)
    W = hat3(w)
    W2 = W @ W
    g = np.eye(4)
    g[:3, :3] += a * W + b * W2
    g[:3, 3] = (np.eye(3) + b * W + c * W2) @ xi[3:]
    return g


#: above this angle the rotation axis is taken from the symmetric part of R
NEAR_PI = np.pi - 0.1


def log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector of R, accurate at every angle in [0, pi].

    The angle is atan2(sin, cos), well conditioned everywhere (arccos is not near 0 and pi).
    Near a half turn the skew part vanishes, so the axis comes from
    sym(R) - cos(theta) I = (1 - cos(theta)) k k^T instead.
    """
    sk = vee3(R - R.T)
    sin_t = 0.5 * float(np.sqrt(sk @ sk))
    cos_t = 0.5 * (float(np.trace(R)) - 1.0)
    theta = float(np.arctan2(sin_t, cos_t))
    if theta < 1e-4:
        # theta / sin(theta) to second order
        return 0.5 * (1.0 + theta * theta / 6.0) * sk
    if theta > NEAR_PI:
        kk = (0.5 * (R + R.T) - cos_t * np.eye(3)) / (1.0 - cos_t)
        j = int(np.argmax(np.diag(kk)))
        axis = kk[:, j] / np.sqrt(kk[j, j])
        if sk @ axis < 0.0:
            axis = -axis
        return theta * axis
    return theta / (2.0 * sin_t) * sk


def log_se3(g: np.ndarray) -> np.ndarray:
    """xi with exp(xi^) = g (principal branch, rotation angle in [0, pi])."""
    w = log_so3(g[:3, :3])
    theta = float(np.sqrt(w @ w))
    W = hat3(w)
    if theta < SERIES_SWITCH:
        t2 = theta * theta
        # V^-1 = I - W/2 + d W^2 with d = (1 - theta/2 cot(theta/2)) / theta^2
        d = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0 + t2**3 / 1209600.0
    else:
        d = (1.0 - 0.5 * theta / np.tan(0.5 * theta)) / theta**2
    Vinv = np.eye(3) - 0.5 * W + d * (W @ W)
    return np.concatenate([w, Vinv @ g[:3, 3]])


def tangent_coefficients(theta: float) -> tuple[np.ndarray, np.ndarray]:
    """c_1..c_4 of T = I + sum_k c_k ad^k and d_k = (dc_k/dtheta)/theta.

    ad_Omega satisfies ad^5 + 2 theta^2 ad^3 + theta^4 ad = 0, so every analytic function of it is
    a polynomial of degree 4 whose coefficients follow from matching f(x) = (1 - e^-x)/x and f'
    at x = +-i theta.
    """
    if theta < SERIES_SWITCH:
        t2 = theta * theta
        t4 = t2 * t2
        t6 = t4 * t2
        t8 = t4 * t4
        c = np.array([
            -0.5 + t4 / 720.0 - t6 / 20160.0 + t8 / 1209600.0,
            1.0 / 6.0 - t4 / 5040.0 + t6 / 181440.0 - t8 / 13305600.0,
            -1.0 / 24.0 + t2 / 360.0 - t4 / 13440.0 + t6 / 907200.0 - t8 / 95800320.0,
            1.0 / 120.0 - t2 / 2520.0 + t4 / 120960.0 - t6 / 9979200.0 + t8 / 1245404160.0,
        ])
        d = np.array([
            t2 / 180.0 - t4 / 3360.0 + t6 / 151200.0 - t8 / 11975040.0,
            -t2 / 1260.0 + t4 / 30240.0 - t6 / 1663200.0 + t8 / 155675520.0,
            1.0 / 180.0 - t2 / 3360.0 + t4 / 151200.0 - t6 / 11975040.0 + t8 / 1452971520.0,
            -1.0 / 1260.0 + t2 / 30240.0 - t4 / 1663200.0 + t6 / 155675520.0
            - t8 / 21794572800.0,
        ])
        return c, d
    s, co = np.sin(theta), np.cos(theta)
    t = theta
    c = np.array([
        (t * s + 4.0 * co - 4.0) / (2.0 * t**2),
        (t * (co + 4.0) - 5.0 * s) / (2.0 * t**3),
        (0.5 * t * s + co - 1.0) / t**4,
        (t * (co + 2.0) - 3.0 * s) / (2.0 * t**5),
    ])
    n1 = t * t * co - 5.0 * t * s - 8.0 * co + 8.0
    n2 = -t * t * s - 7.0 * t * co - 8.0 * t + 15.0 * s
    d = np.array([n1 / (2.0 * t**4), n2 / (2.0 * t**5), n1 / (2.0 * t**6), n2 / (2.0 * t**7)])
    return c, d


def tangent(Omega: np.ndarray) -> np.ndarray:
    """T(Omega): body twist of exp(Omega^) per unit dOmega/dt (right-trivialised dexp)."""
    w = Omega[:3]
    theta = float(np.sqrt(w @ w))
    c, _ = tangent_coefficients(theta)
    a1 = ad(Omega)
    a2 = a1 @ a1
    a3 = a2 @ a1
    a4 = a3 @ a1
    return np.eye(6) + c[0] * a1 + c[1] * a2 + c[2] * a3 + c[3] * a4


def tangent_and_rate(Omega: np.ndarray, Omega_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """T(Omega) and its time derivative dT/dt for dOmega/dt = Omega_dot."""
    w = Omega[:3]
    theta = float(np.sqrt(w @ w))
    c, d = tangent_coefficients(theta)
    wdw = float(w @ Omega_dot[:3])  # theta * dtheta/dt
    a1 = ad(Omega)
    b1 = ad(Omega_dot)
    a2 = a1 @ a1
    a3 = a2 @ a1
    a4 = a3 @ a1
    # d(ad^k)/dt by the product rule, built up one power at a time
    da2 = b1 @ a1 + a1 @ b1
    da3 = da2 @ a1 + a2 @ b1
    da4 = da3 @ a1 + a3 @ b1
    T = np.eye(6) + c[0] * a1 + c[1] * a2 + c[2] * a3 + c[3] * a4
    Tdot = (wdw * (d[0] * a1 + d[1] * a2 + d[2] * a3 + d[3] * a4)
            + c[0] * b1 + c[1] * da2 + c[2] * da3 + c[3] * da4)
    return T, Tdot


def rpy_to_rotation(rpy: np.ndarray | list[float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (fixed-axis roll, pitch, yaw)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr = np.cos(r), np.sin(r)
    cp, sp = np.cos(p), np.sin(p)
    cy, sy = np.cos(y), np.sin(y)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ Ry @ Rx


def pose(position: np.ndarray | list[float], rotation: np.ndarray) -> np.ndarray:
    g = np.eye(4)
    g[:3, :3] = rotation
    g[:3, 3] = np.asarray(position, dtype=float)
    return g


def rotation_of_quaternion(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix of a quaternion, normalised here; a zero or non-finite one gives NaN."""
    n = float(np.sqrt(w * w + x * x + y * y + z * z))
    if not (n > 0.0 and np.isfinite(n)):
        return np.full((3, 3), np.nan)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
