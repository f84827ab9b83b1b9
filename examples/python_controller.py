#!/usr/bin/env python3
"""A fixed-stiffness controller in Python, served over Zenoh: a drop-in for `controller-svc --policy fixed`.

It declares the queryable ``vsj/{run}/controller/step`` and the liveliness token ``vsj/{run}/controller/alive``
(SPEC.md section 3), decodes each StepRequest (bincode with ``struct``, or JSON when the query's encoding is
``application/json``), and answers a StepReply in the same encoding, with the reply marked with that encoding.
A request it cannot serve gets an ErrorReply through ``reply_err`` (codes ``decode``, ``version``, ``run``,
``length``, ``non_finite``, ``sequence``, ``internal``); it then goes on serving.

The policy is the Rust baseline ``FixedStiffness`` (controller-svc/src/policy.rs) in direct mode, to the bit:
- before the first contact, a PD hold of the joints on the main motors,
  ``tau_d[i] = kp (N q_hold[i] - theta_d[i]) - kd theta_d_dot[i]`` with ``q_hold`` the joint angles of the first
  step, ``brake = false``;
- from the first contact on (latched), ``tau_d = 0`` and ``brake = true``;
- ``k_cmd = k_desired = stiffness``; ``theta_r_desired`` from the inverse stiffness map (vsj-dynamics/src/stiffness.rs);
  ``tau_r = 0`` (direct mode: the plant sets k from k_cmd).
A request with ``seq == 0`` starts (or restarts) the run; after that seq must count up by one.

Run the orchestrator against it (it connects to this controller, which listens):

    python examples/python_controller.py --listen tcp/127.0.0.1:7448 &
    orchestrator run scenarios/paper.toml --controller external --connect tcp/127.0.0.1:7448 --policy fixed

or, with no endpoint given, connect to an orchestrator that listens on its default tcp/127.0.0.1:7447:

    orchestrator run scenarios/paper.toml --controller external --policy fixed &
    python examples/python_controller.py

It prints one ``ready`` line on stdout once it serves, and exits cleanly on SIGINT or SIGTERM (or after
``--steps`` served requests).
"""

import argparse
import math
import os
import queue
import signal
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import vsj_wire as wire  # noqa: E402

TAU = 2.0 * math.pi
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


class StiffnessMap:
    """The lever mechanism's stiffness map, as ``vsj_dynamics::StiffnessMap`` (same operations, same order)."""

    def __init__(self, l=0.10, ks=5.0e4, lead=0.005, k_min=500.0, k_max=3000.0):
        self.k0 = 2.0 * ks * l * l
        self.l, self.lead, self.k_min, self.k_max = l, lead, k_min, k_max
        self.r_min = self._pivot_for(k_min)
        r_max = self._pivot_for(k_max)
        self.theta_r_max = TAU * (r_max - self.r_min) / lead

    def _pivot_for(self, k):
        rho = math.sqrt(k / self.k0)
        return rho * self.l / (1.0 + rho)

    def clamp(self, k):
        return min(max(k, self.k_min), self.k_max)

    def theta_for_stiffness(self, k):
        """Inverse map theta_r(k), rad; k is clamped into [k_min, k_max] first."""
        rho = math.sqrt(self.clamp(k) / self.k0)
        r = rho * self.l / (1.0 + rho)
        return min(max(TAU * (r - self.r_min) / self.lead, 0.0), self.theta_r_max)


class FixedStiffness:
    """The fixed-stiffness baseline in direct mode (``FixedStiffness`` with ``FixedStiffnessConfig::default()``)."""

    def __init__(self, stiffness=3000.0, kp=0.05, kd=0.002, reduction=(100.0, 100.0), vsj_map=None):
        self.map = vsj_map or StiffnessMap()
        for name, value in (("pd.kp", kp), ("pd.kd", kd)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} = {value} is invalid: it must be finite and >= 0")
        if not (math.isfinite(stiffness) and self.map.k_min <= stiffness <= self.map.k_max):
            raise ValueError(f"hold stiffness {stiffness} N m/rad lies outside [k_min, k_max] = "
                             f"[{self.map.k_min}, {self.map.k_max}]")
        self.stiffness, self.kp, self.kd, self.reduction = stiffness, kp, kd, list(reduction)
        self.reset()

    @property
    def n(self):
        return len(self.reduction)

    def reset(self):
        self.q_hold = None
        self.braked = False

    def step(self, t, dt, contact, state):
        """The command for [t, t + dt): a dict of the StepReply vectors. Raises WireError on a bad measurement."""
        if not (math.isfinite(t) and math.isfinite(dt) and dt > 0.0):
            raise wire.WireError("non_finite", f"bad step time: t = {t} s, dt = {dt} s")
        for name in wire.STATE_VECTORS:
            if len(state[name]) != self.n:
                raise wire.WireError("length", f"{name} has {len(state[name])} entries, expected {self.n}")
        n = self.n
        self.braked = self.braked or contact
        if self.braked:
            tau_d, brake = [0.0] * n, [True] * n
        else:
            if self.q_hold is None:
                self.q_hold = list(state["q"])
            tau_d = [self.kp * (self.reduction[i] * self.q_hold[i] - state["theta_d"][i])
                     - self.kd * state["theta_d_dot"][i] for i in range(n)]
            brake = [False] * n
        k_desired = [self.stiffness] * n
        theta_r_desired = [self.map.theta_for_stiffness(k) for k in k_desired]
        return dict(tau_d=tau_d, brake=brake, tau_r=[0.0] * n, k_cmd=list(k_desired), k_desired=k_desired,
                    theta_r_desired=theta_r_desired, stats=None)


class Service:
    """One run's request handling: decoding, the run and sequence checks, the policy, the reply."""

    def __init__(self, run, policy):
        self.run, self.policy = run, policy
        self.next_seq = None  # None: the run has not started
        self.served = self.refused = 0

    def handle(self, payload, json_encoded):
        """Returns ``(ok, bytes)``: an encoded StepReply, or an encoded ErrorReply for ``reply_err``."""
        try:
            request = wire.decode_step_request(payload, json_encoded)
            seq = request["seq"]
            if request["run"] != self.run:
                raise wire.WireError("run", f"request run {request['run']!r} differs from the key's run "
                                            f"{self.run!r}", seq)
            if seq == 0:
                self.policy.reset()
                self.next_seq = 0
            if self.next_seq is None:
                raise wire.WireError("sequence", f"run {self.run!r} has not started: its first request must "
                                                 f"have seq 0, got {seq}", seq)
            if seq != self.next_seq:
                raise wire.WireError("sequence", f"expected seq {self.next_seq} in run {self.run!r}, got {seq}",
                                     seq)
            try:
                command = self.policy.step(request["t"], request["dt"], request["contact"], request["state"])
            except wire.WireError as e:
                e.seq = seq
                raise
            except Exception as e:  # a bug in the policy: reset the run, as controller-svc does
                self.next_seq = None
                raise wire.WireError("internal", f"the policy failed internally ({e}); the run was reset "
                                                 "(start again with seq 0)", seq) from None
            reply = dict(version=wire.VERSION, seq=seq, **command)
            try:
                data = wire.encode_step_reply(reply, json_encoded)
            except wire.WireError as e:
                raise wire.WireError("internal", f"the policy produced a non-finite {e.message}", seq) from None
            self.next_seq = seq + 1
            self.served += 1
            return True, data
        except wire.WireError as e:
            self.refused += 1
            return False, wire.encode_error_reply(e.reply(), json_encoded)


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", action="append", default=[], metavar="EP",
                   help="Zenoh endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7447")
    p.add_argument("--listen", action="append", default=[], metavar="EP",
                   help="Zenoh endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7448")
    p.add_argument("--run", default="default", help="run id: the {run} of vsj/{run}/... (default: default)")
    p.add_argument("--stiffness", type=float, default=3000.0, help="joint stiffness held, N m/rad (default 3000)")
    p.add_argument("--kp", type=float, default=0.05, help="pre-impact PD gain on motor angle (default 0.05)")
    p.add_argument("--kd", type=float, default=0.002, help="pre-impact PD gain on motor rate (default 0.002)")
    p.add_argument("--steps", type=int, default=None, metavar="N",
                   help="exit after N served requests (default: serve until SIGINT/SIGTERM)")
    args = p.parse_args(argv)
    if not args.connect and not args.listen:
        args.connect = [DEFAULT_ENDPOINT]
    for c in "/*$?#":
        if c in args.run or not args.run:
            p.error(f"--run {args.run!r} must be one non-empty key-expression chunk")
    return args


def close_bounded(session, seconds=2.0):
    """session.close() can wait on a stuck peer for its internal timeout: bound it."""
    closer = threading.Thread(target=session.close, daemon=True)
    closer.start()
    closer.join(seconds)


def main(argv=None):
    args = parse_args(argv)
    try:
        service = Service(args.run, FixedStiffness(args.stiffness, args.kp, args.kd))
    except ValueError as e:
        print(f"python_controller: {e}", file=sys.stderr)
        return 2
    import zenoh

    stop = threading.Event()

    def on_signal(signum, _frame):
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    queries = queue.Queue()
    step_key = f"vsj/{args.run}/controller/step"
    alive_key = f"vsj/{args.run}/controller/alive"
    session = zenoh.open(wire.loopback_config(zenoh, args.listen, args.connect))
    queryable = token = None
    # Everything below runs under try/finally: a Python-callback queryable still declared when the interpreter
    # exits (say, after an uncaught exception) can hang that exit, so it is always undeclared first.
    try:
        # The callback runs on Zenoh's receive thread: hand the query over and return at once.
        queryable = session.declare_queryable(step_key, queries.put)
        token = session.liveliness().declare_token(alive_key)
        print(f"ready: serving {step_key} (fixed stiffness {args.stiffness} N m/rad)", flush=True)
        while not stop.is_set():
            if args.steps is not None and service.served >= args.steps:
                break
            try:
                query = queries.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                json_encoded = wire.is_json(query.encoding)
                payload = query.payload.to_bytes() if query.payload is not None else b""
                ok, data = service.handle(payload, json_encoded)
                if ok:
                    query.reply(query.key_expr, data, encoding=wire.mime(json_encoded))
                else:
                    query.reply_err(data, encoding=wire.mime(json_encoded))
            except Exception as e:  # keep serving
                print(f"python_controller: could not answer on {step_key}: {e}", file=sys.stderr)
            finally:
                query.drop()
    finally:
        if token is not None:
            token.undeclare()
        if queryable is not None:
            queryable.undeclare()
        while True:  # queries received but not served: finalise them, so that no querier waits on them
            try:
                queries.get_nowait().drop()
            except queue.Empty:
                break
        time.sleep(0.05)  # give the last reply time to leave before the session goes
        close_bounded(session)
        print(f"python_controller: stopping ({service.served} requests served, {service.refused} refused)",
              file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
