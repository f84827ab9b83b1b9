#!/usr/bin/env python3
"""Watch a co-simulation's joint stiffness live: a Zenoh subscriber on ``vsj/{run}/stiffness``.

The controller (controller-svc, or examples/python_controller.py) publishes one StiffnessSample
``{version, run, seq, t, k_actual[], k_desired[]}`` per control step (SPEC.md section 3). This prints one line
per sample: bincode payloads are decoded with ``struct`` as docs/wire-format.md shows, JSON ones (Zenoh encoding
``application/json``) with ``json``.

    # terminal 1: the controller listens
    controller-svc --listen tcp/127.0.0.1:7448 --policy fixed
    # terminal 2: this monitor connects to it
    python examples/monitor_stiffness.py --connect tcp/127.0.0.1:7448
    # terminal 3: a run against that controller
    orchestrator run scenarios/paper.toml --controller external --connect tcp/127.0.0.1:7448

Output: a first line ``# subscribed to vsj/{run}/stiffness`` once the subscription is up (and, with --connect,
a peer is reached), then per sample ``seq=<n> t=<s> k_actual=[...] k_desired=[...]`` (``--format text``, numbers
in shortest round-trip form) or one JSON object per line (``--format jsonl``). The Zenoh session is loopback
friendly: peer mode, multicast scouting off, only the endpoints given.

Exit status: 0 on --count samples, on SIGINT/SIGTERM, or at --timeout without --count; 1 when --timeout
passes before --count samples arrived, or when --connect reaches no peer within --timeout.
"""

import argparse
import json
import os
import queue
import signal
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import vsj_wire as wire  # noqa: E402


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", action="append", default=[], metavar="EP",
                   help="Zenoh endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7448")
    p.add_argument("--listen", action="append", default=[], metavar="EP",
                   help="Zenoh endpoint to listen on (repeatable)")
    p.add_argument("--run", default="default", help="run id: the {run} of vsj/{run}/stiffness (default: default)")
    p.add_argument("--count", type=int, default=None, metavar="N", help="exit after N samples")
    p.add_argument("--timeout", type=float, default=None, metavar="S", help="exit after S seconds in all")
    p.add_argument("--format", choices=("text", "jsonl"), default="text", help="output lines (default text)")
    args = p.parse_args(argv)
    if not args.connect and not args.listen:
        p.error("give --connect EP (a controller's endpoint) or --listen EP")
    if args.count is not None and args.count < 1:
        p.error("--count must be >= 1")
    return args


def format_sample(s, fmt):
    if fmt == "jsonl":
        return json.dumps(s, separators=(",", ":"))
    vec = lambda v: "[" + ", ".join(repr(x) for x in v) + "]"  # noqa: E731
    return f"seq={s['seq']} t={s['t']!r} k_actual={vec(s['k_actual'])} k_desired={vec(s['k_desired'])}"


def main(argv=None):
    args = parse_args(argv)
    import zenoh

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    deadline = None if args.timeout is None else time.monotonic() + args.timeout

    def expired():
        return deadline is not None and time.monotonic() >= deadline

    key = f"vsj/{args.run}/stiffness"
    samples = queue.Queue()  # unbounded: the callback (on Zenoh's receive thread) never blocks
    session = zenoh.open(wire.loopback_config(zenoh, args.listen, args.connect))
    subscriber = None
    received, status = 0, 0
    # Everything below runs under try/finally: a Python-callback subscriber still declared when the interpreter
    # exits (say, after an uncaught exception) can hang that exit, so it is always undeclared first.
    try:
        subscriber = session.declare_subscriber(key, lambda sample: samples.put(
            (sample.payload.to_bytes(), str(sample.encoding))))
        if args.connect:
            # zenoh.open returns before the link is up: wait for a peer, so that "subscribed" means it
            while not session.info.peers_zid():
                if stop.is_set() or expired():
                    print(f"monitor_stiffness: no peer reached on {', '.join(args.connect)}", file=sys.stderr)
                    return 1
                time.sleep(0.01)
            time.sleep(0.1)  # let the subscription's declaration reach the peer
        print(f"# subscribed to {key}", flush=True)
        while not stop.is_set():
            if args.count is not None and received >= args.count:
                break
            if expired():
                if args.count is not None:
                    print(f"monitor_stiffness: timeout after {received} of {args.count} samples", file=sys.stderr)
                    status = 1
                break
            try:
                payload, encoding = samples.get(timeout=0.05)
            except queue.Empty:
                continue
            try:
                sample = wire.decode_stiffness_sample(payload, wire.is_json(encoding))
            except wire.WireError as e:
                print(f"monitor_stiffness: undecodable sample ({encoding}, {len(payload)} bytes): {e}",
                      file=sys.stderr)
                continue
            received += 1
            print(format_sample(sample, args.format), flush=True)
    except BrokenPipeError:  # e.g. piped into `head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    finally:
        if subscriber is not None:
            subscriber.undeclare()
        closer = threading.Thread(target=session.close, daemon=True)
        closer.start()
        closer.join(2.0)
    return status


if __name__ == "__main__":
    sys.exit(main())
