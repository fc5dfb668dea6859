"""Plain NumPy and SciPy baselines of flexquant's semi-discrete model.

Used only by the benchmarks (``benches/work_precision.py``), as the two ways a
Python user would simulate the link without flexquant:

* :func:`simulate_numpy`: explicit central differences (velocity Verlet),
  vectorised over the grid with NumPy, one Python-level step per time step;
* :func:`simulate_solve_ivp`: the same semi-discrete system in first-order
  form, integrated by ``scipy.integrate.solve_ivp(method="BDF")`` with its
  exact (constant, sparse and banded) Jacobian.

Both are written here from the model (the paper's equations, as the
documentation's model page states them), not from
flexquant's code. The plant is the paper's, the disturbance the paper's sine
series, the control either none or the PID law u = -kp theta_n - kd theta_t
- ki Int theta_n acting on the ideal actuator (tau = u: no quantizer, no dead
zone; the work-precision study runs every method on that chain, since a
quantizer makes the right-hand side discontinuous and BDF would crawl).

The semi-discrete model
-----------------------
Nodes z_i = i h, h = L/N, unknowns alpha_1..alpha_N (alpha_0 = 0 is the
clamp) and theta. It is the Lagrangian system of the discrete energy

    E = 1/2 rho sum_j w_j kappa_t,j^2 + 1/2 I theta_t^2
      + 1/2 EI sum_{i=0}^{N-1} b_i c_i^2 + 1/2 T sum_{i=0}^{N-1} (alpha_{i+1} - alpha_i)^2 / h

with kappa_j = alpha_j + z_j theta, c_i the central second difference of
alpha at node i (ghost node alpha_{-1} = alpha_1 from alpha_z(0) = 0, and
c_N = 0 from the moment-free tip), and trapezoidal weights w_j = h (w_N = h/2),
b_i = h (b_0 = h/2). The disturbance does the work sum_j w_j F_j kappa_j, the
damping dissipates c sum_j w_j kappa_t,j^2 and the torque does tau theta.

In the coordinates (kappa, theta) the mass is diagonal, and since the
potential depends on alpha = kappa - z theta, the equations of motion are

    rho w_j kappa_tt,j = w_j F_j - c w_j kappa_t,j - (K alpha)_j,   j = 1..N
    I theta_tt        = tau + z . (K alpha)

with K the (pentadiagonal) Hessian of the potential. K z has only two
nonzero entries, (K z)_1 = 2 EI / h^2 and (K z)_N = T, so the hub equation is
I theta_tt = tau + EI (2 alpha_1 / h^2) + T alpha_N: the paper's
I theta_tt - EI alpha_zz(0) - T alpha(L) = tau with the ghost-node
alpha_zz(0) = 2 alpha_1 / h^2. This is flexquant's model; the NumPy stepper
below must therefore agree with flexquant's explicit scheme to rounding, and
with its implicit scheme to the time discretisation error.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

#: The paper's Section IV plant and disturbance (docs/user_guide/model.md, section 1).
PAPER_PLANT = {"L": 0.419, "EI": 0.157, "T": 0.01, "I": 0.0038, "c": 0.02, "rho": 0.1}
PAPER_DIST = {"offset": 0.6, "amplitudes": (1.0, 1.0, 1.0), "omega": math.pi, "scale": 0.01}
#: PID gains of the paper (Section IV) and its target angle.
PAPER_PID = {"kp": 20.0, "ki": 0.01, "kd": 5.0}
THETA_D = math.radians(15.0)


@dataclass(frozen=True)
class Grid:
    """Nodes and weights of one grid of N intervals (arrays over nodes 1..N)."""

    n: int
    h: float
    z: np.ndarray
    w: np.ndarray

    @classmethod
    def make(cls, n: int, length: float) -> Grid:
        h = length / n
        z = h * np.arange(1, n + 1)
        w = np.full(n, h)
        w[-1] = 0.5 * h
        return cls(n=n, h=h, z=z, w=w)


def stiffness_apply(alpha: np.ndarray, g: Grid, ei: float, tension: float) -> np.ndarray:
    """K alpha, the gradient of the potential energy, matrix-free and vectorised.

    Bending: with the moments m_i = EI b_i c_i / h^2 (m_N = 0 at the free tip),
    dE/dalpha_j = m_{j-1} - 2 m_j + m_{j+1}, plus m_0 once more at j = 1
    through the ghost node. Tension: T/h times the discrete -alpha_zz with the
    natural (free) end at the tip.
    """
    n, h = g.n, g.h
    # Nodal values over nodes -1..N: ghost alpha_{-1} = alpha_1, clamp alpha_0 = 0.
    a = np.concatenate(([alpha[0], 0.0], alpha))
    curv = (a[2:] - 2.0 * a[1:-1] + a[:-2]) / h**2  # c_0..c_{N-1}
    m = np.zeros(n + 2)  # moments over nodes 0..N+1 (zero at N and beyond)
    m[:n] = ei * h * curv / h**2
    m[0] *= 0.5  # b_0 = h/2
    grad = m[:-2] - 2.0 * m[1:-1] + m[2:]  # nodes 1..N
    grad[0] += m[0]  # the ghost node's share of c_0
    d = np.diff(a[1:])  # alpha_{i+1} - alpha_i, i = 0..N-1
    grad += tension / h * (d - np.append(d[1:], 0.0))
    return grad


def stiffness_matrix(g: Grid, ei: float, tension: float):
    """K as a scipy.sparse CSC matrix, K = EI/h^4 D^T B D + T/h G^T G.

    D maps alpha_1..alpha_N to h^2 c_0..h^2 c_{N-1}, B = diag(b), G the forward
    differences alpha_{i+1} - alpha_i, i = 0..N-1 (alpha_0 = 0).
    """
    import scipy.sparse as sp

    n, h = g.n, g.h
    rows, cols, vals = [0], [0], [2.0]  # c_0 h^2 = 2 alpha_1
    for i in range(1, n):  # c_i h^2 = alpha_{i+1} - 2 alpha_i + alpha_{i-1}
        for node, coef in ((i + 1, 1.0), (i, -2.0), (i - 1, 1.0)):
            if node >= 1:
                rows.append(i)
                cols.append(node - 1)
                vals.append(coef)
    d = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    b = np.full(n, h)
    b[0] = 0.5 * h
    gdiff = sp.diags([np.ones(n), -np.ones(n - 1)], [0, -1], shape=(n, n), format="csr")
    k = ei / h**4 * (d.T @ sp.diags(b) @ d) + tension / h * (gdiff.T @ gdiff)
    return k.tocsc()


def disturbance(z: np.ndarray, t: float, dist: dict) -> np.ndarray:
    """F(z, t) = scale z (offset + sum_k a_k sin(k omega z t)), the paper's sines."""
    s = np.full_like(z, dist["offset"])
    for k, a_k in enumerate(dist["amplitudes"], start=1):
        s += a_k * np.sin(k * dist["omega"] * z * t)
    return dist["scale"] * z * s


@dataclass
class Trajectory:
    """Recorded tip deflection alpha(L, t) and hub angle, plus the cost."""

    t: np.ndarray
    tip: np.ndarray
    theta: np.ndarray
    n_steps: int
    wall: float


def explicit_dt_max(n: int, plant: dict = PAPER_PLANT) -> float:
    """Stability limit 2 / omega_max of central differences on a grid, from the
    largest eigenvalue of the undamped system in (kappa, theta) coordinates."""
    import scipy.linalg as sla

    g = Grid.make(n, plant["L"])
    k = stiffness_matrix(g, plant["EI"], plant["T"]).toarray()
    # Stiffness in (kappa, theta): alpha = kappa - z theta.
    p = np.hstack([np.eye(n), -g.z[:, None]])
    kk = p.T @ k @ p
    mass = np.concatenate([plant["rho"] * g.w, [plant["I"]]])
    s = 1.0 / np.sqrt(mass)
    lam = sla.eigvalsh(s[:, None] * kk * s[None, :])
    return 2.0 / math.sqrt(lam[-1])


def simulate_numpy(
    n: int,
    dt: float,
    t_end: float = 10.0,
    record_every: float = 1e-3,
    controller: str = "none",
    plant: dict = PAPER_PLANT,
    dist: dict = PAPER_DIST,
    pid: dict = PAPER_PID,
    theta_d: float = THETA_D,
) -> Trajectory:
    """Central differences (kick-drift-kick) in (kappa, theta), vectorised with NumPy.

    The damping is centred (the half-step velocity carries it: (1 + dt c / 2 rho)
    divides the first half kick), so the stability limit dt < 2/omega_max does
    not depend on c. The torque is computed from the state at the start of each
    step and held over it (the PID's sampled form with Ts = dt). Starts from the
    paper's alpha(z, 0) = 0.5 z^2 at rest. ``record_every`` must be a multiple
    of dt.
    """
    g = Grid.make(n, plant["L"])
    rho, c, inertia = plant["rho"], plant["c"], plant["I"]
    ei, ten = plant["EI"], plant["T"]
    steps = round(t_end / dt)
    stride = round(record_every / dt)
    if abs(stride * dt - record_every) > 1e-9 * record_every:
        raise ValueError(f"record_every = {record_every} is not a multiple of dt = {dt}")
    rho_w = rho * g.w
    damp = 0.5 * dt * c / rho

    kappa = 0.5 * g.z**2  # theta = 0, so kappa = alpha
    kappa_t = np.zeros(n)
    theta = theta_t = integral = 0.0

    def accelerations(kappa, theta, t):
        """Undamped accelerations of kappa and theta without the torque."""
        alpha = kappa - g.z * theta
        k_alpha = stiffness_apply(alpha, g, ei, ten)
        a_kappa = disturbance(g.z, t, dist) / rho - k_alpha / rho_w
        # I theta_tt = tau + EI alpha_zz(0) + T alpha(L), alpha_zz(0) = 2 alpha_1 / h^2.
        a_theta_free = (ei * 2.0 * alpha[0] / g.h**2 + ten * alpha[-1]) / inertia
        return a_kappa, a_theta_free

    n_rec = steps // stride + 1
    rec_t = np.empty(n_rec)
    rec_tip = np.empty(n_rec)
    rec_theta = np.empty(n_rec)
    t0 = time.perf_counter()
    a_kappa, a_theta = accelerations(kappa, theta, 0.0)
    for step in range(steps + 1):
        t = step * dt
        if step % stride == 0:
            r = step // stride
            rec_t[r] = t
            rec_tip[r] = kappa[-1] - g.z[-1] * theta
            rec_theta[r] = theta
        if step == steps:
            break
        if controller == "pid":
            theta_n = theta - theta_d
            tau = -pid["kp"] * theta_n - pid["kd"] * theta_t - pid["ki"] * integral
            integral += theta_n * dt
        else:
            tau = 0.0
        # Half kick (damping implicit at the half step), drift, half kick.
        kappa_t = (kappa_t + 0.5 * dt * a_kappa) / (1.0 + damp)
        theta_t += 0.5 * dt * (a_theta + tau / inertia)
        kappa += dt * kappa_t
        theta += dt * theta_t
        a_kappa, a_theta = accelerations(kappa, theta, t + dt)
        kappa_t = (1.0 - damp) * kappa_t + 0.5 * dt * a_kappa
        theta_t += 0.5 * dt * (a_theta + tau / inertia)
    wall = time.perf_counter() - t0
    return Trajectory(rec_t, rec_tip, rec_theta, steps, wall)


def first_order_system(
    n: int,
    controller: str = "none",
    plant: dict = PAPER_PLANT,
    dist: dict = PAPER_DIST,
    pid: dict = PAPER_PID,
    theta_d: float = THETA_D,
):
    """y' = A y + b(t) for y = (kappa_1..N, theta, kappa_t 1..N, theta_t[, Int theta_n]).

    Returns (A as sparse CSC, b(t), y0, grid). A is the exact Jacobian; it is
    banded (bandwidth 2 in each block) apart from the theta column and row,
    which touch only kappa_1 and kappa_N (K z = 2 EI/h^2 e_1 + T e_N).
    The PID's integral is the optional last component; the control is the
    continuous-time law.
    """
    import scipy.sparse as sp

    g = Grid.make(n, plant["L"])
    rho, c, inertia = plant["rho"], plant["c"], plant["I"]
    k = stiffness_matrix(g, plant["EI"], plant["T"])
    kz = k @ g.z
    inv_mw = sp.diags(1.0 / (rho * g.w))
    pid_on = controller == "pid"
    m = n + 1  # positions (kappa, theta)
    size = 2 * m + (1 if pid_on else 0)
    # Position block of the accelerations: d(kappa_tt, theta_tt) / d(kappa, theta).
    acc_pos = sp.bmat(
        [
            [-inv_mw @ k, sp.csc_matrix((inv_mw @ kz)[:, None])],
            [sp.csr_matrix(kz[None, :] / inertia), sp.csr_matrix([[-(g.z @ kz) / inertia]])],
        ]
    )
    damp = np.concatenate([np.full(n, -c / rho), [0.0]])
    blocks = [
        [None, sp.identity(m), None],
        [acc_pos, sp.diags(damp), None],
        [None, None, None],
    ]
    if pid_on:
        # theta_tt gets -(kp theta + kd theta_t + ki Int)/I (theta_d enters b);
        # d(Int theta_n)/dt = theta - theta_d.
        ctl_pos = sp.lil_matrix((m, m))
        ctl_pos[n, n] = -pid["kp"] / inertia
        ctl_vel = sp.lil_matrix((m, m))
        ctl_vel[n, n] = -pid["kd"] / inertia
        col_int = sp.lil_matrix((m, 1))
        col_int[n, 0] = -pid["ki"] / inertia
        row_int = sp.lil_matrix((1, m))
        row_int[0, n] = 1.0
        blocks[1] = [acc_pos + ctl_pos, sp.diags(damp) + ctl_vel, col_int]
        blocks[0][2] = sp.csr_matrix((m, 1))
        blocks[2] = [row_int, sp.csr_matrix((1, m)), sp.csr_matrix((1, 1))]
        a = sp.bmat(blocks)
    else:
        a = sp.bmat([row[:2] for row in blocks[:2]])
    a = sp.csc_matrix(a)
    assert a.shape == (size, size)

    const = np.zeros(size)
    if pid_on:
        const[m + n] = pid["kp"] * theta_d / inertia
        const[-1] = -theta_d
    vel_rows = slice(m, m + n)

    def forcing(t: float) -> np.ndarray:
        b = const.copy()
        b[vel_rows] += disturbance(g.z, t, dist) / rho
        return b

    y0 = np.zeros(size)
    y0[:n] = 0.5 * g.z**2
    return a, forcing, y0, g


def simulate_solve_ivp(
    n: int,
    rtol: float,
    atol: float | None = None,
    t_end: float = 10.0,
    record_every: float = 1e-3,
    controller: str = "none",
    method: str = "BDF",
) -> Trajectory:
    """The first-order system by ``solve_ivp`` with its exact sparse Jacobian.

    ``atol`` defaults to 1e-3 rtol (positions are ~0.1 m, velocities ~1 m/s).
    Output by the solver's dense output at the recording instants.
    """
    from scipy.integrate import solve_ivp

    a, forcing, y0, g = first_order_system(n, controller)

    def rhs(t, y):
        return a @ y + forcing(t)

    n_rec = round(t_end / record_every) + 1
    t_eval = np.linspace(0.0, t_end, n_rec)
    t0 = time.perf_counter()
    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        y0,
        method=method,
        jac=a,
        t_eval=t_eval,
        rtol=rtol,
        atol=1e-3 * rtol if atol is None else atol,
    )
    wall = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    theta = sol.y[n]
    tip = sol.y[n - 1] - g.z[-1] * theta
    return Trajectory(sol.t, tip, theta, int(sol.nfev), wall)
