"""The adjustment motors' hard stops under fmpy against the independent model, which locates them as
terminal events of solve_ivp (reference_model.py): motors that hit, sit on and leave both stops, in
both directions, with the arrival inside a communication step and on its edge. Every output must
agree to 1e-6 of the signal's largest magnitude (SPEC.md section 2, "accuracy"), and no output may
ever be outside [0, theta_r_max] or [k_min, k_max]."""

import math

import numpy as np
import fmpy

import reference_model as ref

H = 0.01
NAMES = ["theta_r[1]", "theta_r[2]", "theta_r_dot[1]", "theta_r_dot[2]", "k[1]", "k[2]", "q[1]", "q[2]",
         "qd[1]", "qd[2]", "base.omega", "energy", "deflection[1]", "deflection[2]"]
WORST = {}


def run_both(fmu, start_values, schedule, stop_time):
    """The FMU under fmpy and the reference model, with the inputs of `schedule(t)` held per step."""
    times = np.arange(0.0, stop_time + H / 2, H)
    columns = sorted({name for t in times for name in schedule(t)})
    signal = np.zeros(len(times), dtype=[("time", np.float64)] + [(c, np.float64) for c in columns])
    signal["time"] = times
    for n, t in enumerate(times):
        for name, value in schedule(t).items():
            signal[name][n] = value
    result = fmpy.simulate_fmu(fmu, fmi_type="CoSimulation", start_time=0.0, stop_time=stop_time,
                               output_interval=H, start_values=start_values, input=signal, output=NAMES)

    def held(t):
        u = schedule(t)
        return {"tau_r": [u.get("tau_r[1]", 0.0), u.get("tau_r[2]", 0.0)],
                "tau_d": [u.get("tau_d[1]", 0.0), u.get("tau_d[2]", 0.0)]}

    params = ref.Params(init_k=[start_values.get("init.k[1]", 3000.0), start_values.get("init.k[2]", 3000.0)])
    events = []
    rows = ref.simulate(params, steps=len(times) - 1, h=H, inputs=held, events=events)
    return result, rows, events, params


def check(label, result, rows, params):
    assert len(result["time"]) == len(rows)
    for i in (1, 2):
        th, k = result[f"theta_r[{i}]"], result[f"k[{i}]"]
        assert np.all(th >= 0.0) and np.all(th <= params.theta_r_max), f"{label}: theta_r[{i}] leaves its stops"
        assert np.all(k >= 500.0) and np.all(k <= 3000.0), f"{label}: k[{i}] leaves [k_min, k_max]"
    worst = {}
    for name in NAMES:
        expected = np.array([r[name] for r in rows])
        scale = max(np.max(np.abs(expected)), 1e-300)
        worst[name] = float(np.max(np.abs(result[name] - expected)) / scale)
    WORST[label] = max(worst.values())
    print(f"{label}: worst error {max(worst.values()):.3e} of the signal's magnitude ({max(worst, key=worst.get)})")
    assert max(worst.values()) < 1e-6, worst


def test_low_stop_arrival_inside_a_step_sit_and_leave_both_ways(fmu_path):
    """Joint 2 runs down to its lower stop (arrival between communication points), sits there, then
    leaves when its torque turns inward; after the impact a small inward torque against the oscillating
    tau_R makes it leave and come back within steps. Joint 1 sits on its upper stop, is pulled off by
    tau_R after the impact (a departure inside a step) and pushed back up by its torque."""

    def schedule(t):
        return {"tau_r[1]": 0.0005, "tau_r[2]": -3.0 if t < 1.6 - 1e-9 else (0.002 if t < 2.6 - 1e-9 else 1.0),
                "tau_d[1]": 0.0, "tau_d[2]": 0.0}

    result, rows, events, params = run_both(fmu_path, {"init.k[2]": 800.0}, schedule, 3.0)
    arrivals = [e for e in events if e[2] == "arrival"]
    departures = [e for e in events if e[2] == "departure"]
    assert any(e[1] == 2 and abs(e[0] / H - round(e[0] / H)) > 1e-3 for e in arrivals), events
    assert any(e[1] == 1 for e in departures) and any(e[1] == 2 for e in departures), events
    assert any(e[1] == 1 for e in arrivals), "joint 1 comes back to its upper stop"
    print(f"low and high stops: {len(arrivals)} arrivals and {len(departures)} departures located inside steps")
    check("low and high stops", result, rows, params)


def test_arrival_on_the_edge_of_a_communication_step(fmu_path):
    """Before the impact the springs are relaxed, so tau_R = 0 and the motor obeys J thdd + phi thd = tau
    alone: theta(t) = theta0 + (tau/phi)(t - (J/phi)(1 - exp(-phi t / J))). theta0 is chosen so that joint 2
    reaches its lower stop 0.1 us before the communication point t = 0.5 s, and joint 1 its upper stop 0.1 us
    after t = 0.8 s: the last substep of one step, the first of the next. (Exactly on a communication point,
    the output there is the state just before or just after the arrival depending on the last ulp of each
    integration, so two correct models may differ there by the whole speed: the test keeps 0.1 us away.)"""
    p = ref.Params()
    J, phi = p.Jr[0], p.phir[0]

    def travel(tau, t):
        return tau / phi * (t - J / phi * (1.0 - math.exp(-phi * t / J)))

    def stiffness_at(theta):
        return p.stiffness(theta)[0]

    theta2 = -travel(-2.0, 0.5 - 1e-7)               # down to 0 just before 0.5 s
    theta1 = p.theta_r_max - travel(2.0, 0.8 + 1e-7)  # up to theta_r_max just after 0.8 s
    start = {"init.k[1]": stiffness_at(theta1), "init.k[2]": stiffness_at(theta2)}

    def schedule(t):
        return {"tau_r[1]": 2.0, "tau_r[2]": -2.0}

    result, rows, events, params = run_both(fmu_path, start, schedule, 1.0)
    for joint, arrival in ((2, 0.5 - 1e-7), (1, 0.8 + 1e-7)):
        times = [e[0] for e in events if e[1] == joint and e[2] == "arrival"]
        assert len(times) == 1 and abs(times[0] - arrival) < 1e-9, (joint, times)
    t = result["time"]
    for name, arrival in (("theta_r[2]", 0.5 - 1e-7), ("theta_r[1]", 0.8 + 1e-7)):
        after = t >= arrival
        stop = 0.0 if name == "theta_r[2]" else params.theta_r_max
        assert np.all(np.abs(result[name][after] - stop) < 1e-9), (name, result[name][after][:3])
        assert np.all(result[name.replace("theta_r", "theta_r_dot")][after] == 0.0)
    check("arrival on the edge", result, rows, params)


def test_zz_worst_error_across_the_stop_scenarios():
    """Prints the worst error against the independent model over the stop scenarios that ran
    (the issue's closing note quotes it); each scenario already asserted its own bound."""
    if not WORST:
        return
    label = max(WORST, key=WORST.get)
    print(f"worst error across {len(WORST)} stop scenarios: {WORST[label]:.3e} of the signal's magnitude ({label})")
    assert WORST[label] < 1e-6
