"""An independent model of the VSJ space manipulator (SPEC.md section 1), written from scratch in
numpy for the tests: the Lagrangian mass matrix from explicit COM Jacobians, Coriolis terms from
dM/dx (c = Mdot xd - 1/2 d(xd^T M xd)/dx), and scipy's DOP853 at rtol 1e-11 as the integrator.
The adjustment motors' hard stops (SPEC.md section 2, "stops") are located in time as terminal
events of solve_ivp: a free motor arrives when its angle reaches a stop (put there at rest), and a
motor on a stop departs when the net torque at rest turns inward. It shares no code with the Rust
physics crate."""

import math

import numpy as np
from scipy.integrate import solve_ivp

N_LINKS = 2
NQ = 3 + N_LINKS


class Params:
    def __init__(self, **overrides):
        self.m = [100.0] + [10.0] * N_LINKS
        self.J = [50.0 / 3.0] + [5.0 / 6.0] * N_LINKS
        self.l0 = 0.5
        self.a = [0.5] * N_LINKS
        self.b = [0.5] * N_LINKS
        self.N = [100.0] * N_LINKS
        self.Jd = [1e-4] * N_LINKS
        self.phid = [1e-3] * N_LINKS
        self.Jr = [0.106] * N_LINKS
        self.phir = [0.5] * N_LINKS
        self.L, self.ks, self.lead = 0.10, 5.0e4, 0.005
        self.k_min, self.k_max = 500.0, 3000.0
        self.t0, self.duration, self.F = 2.0, 0.1, (30.0, 40.0)
        self.init_k = [3000.0] * N_LINKS
        self.tau_r_max = [math.inf] * N_LINKS
        self.mode = 0
        for key, value in overrides.items():
            setattr(self, key, value)
        self.K0 = 2.0 * self.ks * self.L ** 2
        self.r_min = self.pivot_for(self.k_min)
        self.theta_r_max = 2 * math.pi * (self.pivot_for(self.k_max) - self.r_min) / self.lead

    def pivot_for(self, k):
        rho = math.sqrt(k / self.K0)
        return rho * self.L / (1.0 + rho)

    def stiffness(self, theta_r):
        r = self.r_min + self.lead * theta_r / (2 * math.pi)
        k = self.K0 * (r / (self.L - r)) ** 2
        dk_dr = 2 * self.K0 * r * self.L / (self.L - r) ** 3
        return k, dk_dr * self.lead / (2 * math.pi)

    def theta_for(self, k):
        return 2 * math.pi * (self.pivot_for(k) - self.r_min) / self.lead


def chain_terms(p, x):
    """Per body: list of (length, angle, dangle/dx) whose sum with (x0, y0) gives its COM."""
    angles = [x[2]]
    for i in range(N_LINKS):
        angles.append(angles[-1] + x[3 + i])
    dphi = []
    for body in range(N_LINKS + 1):
        d = np.zeros(NQ)
        d[2] = 1.0
        d[3:3 + body] = 1.0
        dphi.append(d)
    bodies = [[]]
    chain = [(p.l0, angles[0], dphi[0])]
    for i in range(N_LINKS):
        bodies.append(chain + [(p.a[i], angles[i + 1], dphi[i + 1])])
        chain = chain + [(p.a[i] + p.b[i], angles[i + 1], dphi[i + 1])]
    return bodies, chain, dphi


def point(x, terms):
    return np.array([x[0] + sum(l * math.cos(a) for l, a, _ in terms), x[1] + sum(l * math.sin(a) for l, a, _ in terms)])


def jacobian(terms):
    jac = np.zeros((2, NQ))
    jac[0, 0] = 1.0
    jac[1, 1] = 1.0
    for l, a, d in terms:
        jac[0] += -l * math.sin(a) * d
        jac[1] += l * math.cos(a) * d
    return jac


def jacobian_dx(terms):
    """dJ[:, c]/dx_e as array [2, c, e]."""
    out = np.zeros((2, NQ, NQ))
    for l, a, d in terms:
        dd = np.outer(d, d)
        out[0] += -l * math.cos(a) * dd
        out[1] += -l * math.sin(a) * dd
    return out


def mass_matrix_and_bias(p, x, xd):
    bodies, tip, dphi = chain_terms(p, x)
    M = np.zeros((NQ, NQ))
    dM = np.zeros((NQ, NQ, NQ))  # dM[a, b] / dx[e]
    for j, terms in enumerate(bodies):
        jv = jacobian(terms)
        djv = jacobian_dx(terms)
        M += p.m[j] * jv.T @ jv + p.J[j] * np.outer(dphi[j], dphi[j])
        cross = np.einsum("kae,kb->abe", djv, jv)
        dM += p.m[j] * (cross + cross.transpose(1, 0, 2))
    mdot = np.einsum("abe,e->ab", dM, xd)
    grad = 0.5 * np.einsum("a,abe,b->e", xd, dM, xd)
    return M, mdot @ xd - grad, jacobian(tip), point(x, tip)


FREE, LOW, HIGH = "free", "low", "high"


def rest_torque(p, y, drive, i, theta_r):
    """tau_r - tau_R of motor i at rest at theta_r, with the deflection of y."""
    s = y[3 + i] - y[2 * NQ + i] / p.N[i]
    return drive["tau_r"][i] - 0.5 * s * s * p.stiffness(theta_r)[1]


def settle(p, y, drive, modes):
    """The stop rule at an instant: arrivals put a motor on its stop at rest; a motor on a stop
    leaves it when the net torque at rest points inward."""
    for i in range(N_LINKS):
        ir, iv = 2 * NQ + 4 + i, 2 * NQ + 6 + i
        if modes[i] == FREE:
            if y[ir] < 0.0 or (y[ir] == 0.0 and y[iv] <= 0.0):
                modes[i], y[ir], y[iv] = LOW, 0.0, 0.0
            elif y[ir] > p.theta_r_max or (y[ir] == p.theta_r_max and y[iv] >= 0.0):
                modes[i], y[ir], y[iv] = HIGH, p.theta_r_max, 0.0
        if modes[i] == LOW and rest_torque(p, y, drive, i, 0.0) > 0.0:
            modes[i] = FREE
        elif modes[i] == HIGH and rest_torque(p, y, drive, i, p.theta_r_max) < 0.0:
            modes[i] = FREE


# solve_ivp fires a direction=-1 event on a step from g = 0 to g = 0, so a function that is exactly
# zero over an interval (a motor on its stop before any deflection, or one that has just departed and
# not yet moved by an ulp) fires at every step, at the same instant, forever. The stop rule is strict
# (settle: a departure needs the rest torque to point inward, an arrival needs the motor past the
# stop), so each function is offset by TIE: an exact zero stays on its side, and any value that is
# not zero is moved by far less than an ulp of the quantities compared.
TIE = 1e-300


def stop_events(p, drive, modes):
    """One terminal event per motor and stop, each crossing from > 0 to < 0 when it fires."""
    events = []
    for i in range(N_LINKS):
        ir = 2 * NQ + 4 + i
        if modes[i] == FREE:
            funcs = [lambda t, y, ir=ir: y[ir] + TIE, lambda t, y, ir=ir: p.theta_r_max - y[ir] + TIE]
        elif modes[i] == LOW:
            funcs = [lambda t, y, i=i: TIE - rest_torque(p, y, drive, i, 0.0)]
        else:
            funcs = [lambda t, y, i=i: rest_torque(p, y, drive, i, p.theta_r_max) + TIE]
        for side, f in enumerate(funcs):
            f.terminal, f.direction = True, -1
            events.append((i, side if modes[i] == FREE else None, f))
    return events


def on_event(p, y, drive, modes, i, side):
    """An event of motor i fired: a free motor arrives at the stop of `side` (0 low, 1 high), a
    motor on a stop departs."""
    ir, iv = 2 * NQ + 4 + i, 2 * NQ + 6 + i
    if modes[i] == FREE:
        modes[i] = LOW if side == 0 else HIGH
        y[ir], y[iv] = (0.0 if side == 0 else p.theta_r_max), 0.0
        settle(p, y, drive, modes)
    else:
        modes[i] = FREE


def rhs(p, y, drive, modes=None):
    x, xd = y[:NQ], y[NQ:2 * NQ]
    th_d, thd_d = y[2 * NQ:2 * NQ + 2], y[2 * NQ + 2:2 * NQ + 4]
    th_r, thd_r = y[2 * NQ + 4:2 * NQ + 6], y[2 * NQ + 6:2 * NQ + 8]
    M, bias, jtip, _ = mass_matrix_and_bias(p, x, xd)
    Q = jtip.T @ np.array(drive["force"]) - bias
    Q[2] += drive["tau_base"]
    dy = np.zeros_like(y)
    dy[:NQ] = xd
    for i in range(N_LINKS):
        k, dk = (drive["k_direct"][i], 0.0) if p.mode == 1 else p.stiffness(th_r[i])
        s = x[3 + i] - th_d[i] / p.N[i]
        Q[3 + i] -= k * s
        if drive["brake"][i]:
            dy[2 * NQ + i] = dy[2 * NQ + 2 + i] = 0.0
        else:
            dy[2 * NQ + i] = thd_d[i]
            dy[2 * NQ + 2 + i] = (drive["tau_d"][i] - p.phid[i] * thd_d[i] + k / p.N[i] * s) / p.Jd[i]
        if p.mode == 0 and (modes is None or modes[i] == FREE):
            dy[2 * NQ + 4 + i] = thd_r[i]
            dy[2 * NQ + 6 + i] = (drive["tau_r"][i] - 0.5 * s * s * dk - p.phir[i] * thd_r[i]) / p.Jr[i]
    dy[NQ:2 * NQ] = np.linalg.solve(M, Q)
    return dy


def observe(p, y, k_direct):
    x, xd = y[:NQ], y[NQ:2 * NQ]
    bodies, tip, dphi = chain_terms(p, x)
    P = np.zeros(2)
    L_origin = 0.0
    com = np.zeros(2)
    kinetic = 0.0
    for j, terms in enumerate(bodies):
        c = point(x, terms)
        v = jacobian(terms) @ xd
        w = dphi[j] @ xd
        P += p.m[j] * v
        L_origin += p.J[j] * w + p.m[j] * (c[0] * v[1] - c[1] * v[0])
        com += p.m[j] * c
        kinetic += 0.5 * p.m[j] * v @ v + 0.5 * p.J[j] * w * w
    com /= sum(p.m)
    out = {"base.omega": xd[2], "base.theta": x[2], "base.vx": xd[0], "base.vy": xd[1],
           "momentum.Px": P[0], "momentum.Py": P[1], "momentum.L": L_origin - (com[0] * P[1] - com[1] * P[0])}
    v_tip = jacobian(tip) @ xd
    out["ee.vx"], out["ee.vy"] = v_tip
    energy = kinetic
    for i in range(N_LINKS):
        th_r = y[2 * NQ + 4 + i]
        k = k_direct[i] if p.mode == 1 else p.stiffness(th_r)[0]
        s = x[3 + i] - y[2 * NQ + i] / p.N[i]
        energy += 0.5 * p.Jd[i] * y[2 * NQ + 2 + i] ** 2 + 0.5 * p.Jr[i] * y[2 * NQ + 6 + i] ** 2 + 0.5 * k * s * s
        out[f"q[{i + 1}]"] = x[3 + i]
        out[f"qd[{i + 1}]"] = xd[3 + i]
        out[f"theta_d_dot[{i + 1}]"] = y[2 * NQ + 2 + i]
        out[f"theta_r[{i + 1}]"] = th_r
        out[f"theta_r_dot[{i + 1}]"] = y[2 * NQ + 6 + i]
        out[f"k[{i + 1}]"] = k
        out[f"deflection[{i + 1}]"] = s
    out["energy"] = energy
    return out


def simulate(p, steps, h, inputs=lambda t: {}, events=None):
    """Co-simulation semantics of SPEC section 2: inputs sampled at each communication point and held.
    `events`, a list, receives (t, joint, "arrival" or "departure") of every stop event."""
    y = np.zeros(2 * NQ + 4 * N_LINKS)
    for i in range(N_LINKS):
        y[2 * NQ + 4 + i] = p.theta_for(p.init_k[i])
    k_direct = list(p.init_k)
    modes = [FREE] * N_LINKS
    if p.mode == 0:
        settle(p, y, {"tau_r": [0.0] * N_LINKS}, modes)
    log = events if events is not None else []
    rows = [dict(observe(p, y, k_direct), time=0.0)]
    for n in range(steps):
        t = n * h
        u = {"tau_d": [0.0] * N_LINKS, "tau_r": [0.0] * N_LINKS, "brake": [False] * N_LINKS,
             "k_cmd": [3000.0] * N_LINKS, "tau_base": 0.0, "F_ext": (0.0, 0.0)}
        u.update(inputs(t))
        u["tau_r"] = [min(max(v, -m), m) for v, m in zip(u["tau_r"], p.tau_r_max)]
        if p.mode == 1:
            k_direct = [min(max(k, p.k_min), p.k_max) for k in u["k_cmd"]]
        for i in range(N_LINKS):
            if u["brake"][i]:
                y[2 * NQ + 2 + i] = 0.0
        edges = [t] + [e for e in (p.t0, p.t0 + p.duration) if t + 1e-9 < e < t + h - 1e-9] + [t + h]
        for a, b in zip(edges, edges[1:]):
            hit = p.t0 <= 0.5 * (a + b) < p.t0 + p.duration
            force = (u["F_ext"][0] + (p.F[0] if hit else 0.0), u["F_ext"][1] + (p.F[1] if hit else 0.0))
            drive = dict(u, force=force, k_direct=k_direct)
            if p.mode == 1:
                sol = solve_ivp(lambda _t, yy: rhs(p, yy, drive), (a, b), y, method="DOP853", rtol=1e-11, atol=1e-13)
                assert sol.success, sol.message
                y = sol.y[:, -1]
                continue
            y = np.array(y)
            settle(p, y, drive, modes)
            while True:
                watched = stop_events(p, drive, modes)
                sol = solve_ivp(lambda _t, yy: rhs(p, yy, drive, modes), (a, b), y, method="DOP853",
                                rtol=1e-11, atol=1e-13, events=[f for _, _, f in watched])
                assert sol.success, sol.message
                if sol.status != 1:
                    y = sol.y[:, -1]
                    break
                fired = min((times[0], j) for j, times in enumerate(sol.t_events) if len(times))
                a, j = fired
                y = np.array(sol.y_events[j][0])
                i, side, _ = watched[j]
                log.append((a, i + 1, "arrival" if modes[i] == FREE else "departure"))
                on_event(p, y, drive, modes, i, side)
                if a >= b:
                    break
            settle(p, y, drive, modes)
        rows.append(dict(observe(p, y, k_direct), time=t + h))
    return rows
