"""The VSJ co-simulation wire format (docs/wire-format.md, SPEC.md section 3) in plain Python.

Payloads are JSON when their Zenoh encoding is ``application/json`` and bincode 2 (standard
configuration, fixed-int, little-endian) otherwise. bincode is read and written with ``struct``:

- ``u32``/``u64``: 4/8 little-endian bytes; ``f64``: 8 bytes IEEE 754 little-endian;
- ``bool``: one byte, 0 or 1 (anything else is invalid);
- ``Vec<T>`` and ``String``: a ``u64`` length, then the items (UTF-8 bytes for a string);
- ``Option<T>``: a tag byte 0 (None) or 1 followed by the value.

Decoding validates like the Rust side (``vsj-protocol/src/codec.rs``): a malformed or truncated payload
raises :class:`WireError` with code ``decode``; a NaN or infinity ``non_finite``; a wrong protocol version
``version``; a vector without one entry per joint ``length``. Messages are plain dicts with the field
names of the Rust types (``tau_R`` included).

This module is shared by the examples (``monitor_stiffness.py``, ``python_controller.py``) and the tests;
it only needs the standard library. Run it to print the worked example of docs/wire-format.md.
"""

import argparse
import json
import math
import struct

VERSION = 1
JSON_MIME = "application/json"
BINCODE_MIME = "application/octet-stream"
MAX_PAYLOAD = 1 << 20

STATE_SCALARS_HEAD = ("base_x", "base_y", "base_theta", "base_vx", "base_vy", "base_omega")
STATE_VECTORS = ("q", "qd", "theta_d", "theta_d_dot", "theta_r", "theta_r_dot", "k", "deflection",
                 "tau_spring", "tau_R")
STATE_SCALARS_TAIL = ("ee_x", "ee_y", "ee_vx", "ee_vy", "momentum_px", "momentum_py", "momentum_l", "energy")
REPLY_VECTORS = ("tau_d", "brake", "tau_r", "k_cmd", "k_desired", "theta_r_desired")
ERROR_CODES = ("decode", "version", "run", "length", "non_finite", "sequence", "internal")


class WireError(Exception):
    """A message that cannot be accepted, with its SPEC section 3 error code and the request's seq (0 if unknown)."""

    def __init__(self, code, message, seq=0):
        assert code in ERROR_CODES, code
        super().__init__(f"{code}: {message}")
        self.code, self.message, self.seq = code, message, seq

    def reply(self):
        """The ErrorReply dict of this error."""
        return dict(version=VERSION, seq=self.seq, code=self.code, message=self.message)


def is_json(encoding):
    """True when a Zenoh encoding (an ``Encoding``, a string or None) means JSON; bincode otherwise."""
    text = "" if encoding is None else str(encoding)
    return text == JSON_MIME or text.startswith(JSON_MIME + ";")


def mime(json_encoded):
    """The Zenoh encoding string of a payload, JSON or bincode."""
    return JSON_MIME if json_encoded else BINCODE_MIME


# ---------------------------------------------------------------------------------------------- bincode

class Reader:
    """Reads bincode fields in order; any truncation or invalid value raises WireError("decode")."""

    def __init__(self, payload):
        self.b, self.i = bytes(payload), 0

    def take(self, fmt):
        size = struct.calcsize("<" + fmt)
        if self.i + size > len(self.b):
            raise WireError("decode", f"truncated payload: {len(self.b)} bytes, needed more at byte {self.i}")
        (value,) = struct.unpack_from("<" + fmt, self.b, self.i)
        self.i += size
        return value

    def u32(self):
        return self.take("I")

    def u64(self):
        return self.take("Q")

    def f64(self):
        return self.take("d")

    def bool(self):
        tag = self.take("B")
        if tag > 1:
            raise WireError("decode", f"invalid bool byte {tag:#04x} at byte {self.i - 1}")
        return tag == 1

    def vec(self, item, item_size):
        n = self.u64()
        if n * item_size > len(self.b) - self.i:
            raise WireError("decode", f"vector of {n} items runs past the end of the payload")
        return [item() for _ in range(n)]

    def f64s(self):
        return self.vec(self.f64, 8)

    def bools(self):
        return self.vec(self.bool, 1)

    def string(self):
        n = self.u64()
        if n > len(self.b) - self.i:
            raise WireError("decode", f"string of {n} bytes runs past the end of the payload")
        raw = self.b[self.i:self.i + n]
        self.i += n
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise WireError("decode", f"string is not UTF-8: {e}") from None

    def option(self, read):
        return read() if self.bool() else None

    def finish(self, message):
        if self.i != len(self.b):
            raise WireError("decode", f"{len(self.b) - self.i} trailing bytes after the message")
        return message


class Writer:
    """Writes bincode fields in order."""

    def __init__(self):
        self.parts = []

    def u32(self, v):
        self.parts.append(struct.pack("<I", v))

    def u64(self, v):
        self.parts.append(struct.pack("<Q", v))

    def f64(self, v):
        self.parts.append(struct.pack("<d", v))

    def bool(self, v):
        self.parts.append(b"\x01" if v else b"\x00")

    def f64s(self, values):
        self.u64(len(values))
        self.parts.append(struct.pack(f"<{len(values)}d", *values))

    def bools(self, values):
        self.u64(len(values))
        self.parts.append(bytes(1 if v else 0 for v in values))

    def string(self, s):
        raw = s.encode("utf-8")
        self.u64(len(raw))
        self.parts.append(raw)

    def bytes(self):
        return b"".join(self.parts)


def _read_state(r):
    s = {}
    for name in STATE_SCALARS_HEAD:
        s[name] = r.f64()
    for name in STATE_VECTORS:
        s[name] = r.f64s()
    for name in STATE_SCALARS_TAIL:
        s[name] = r.f64()
    return s


def _write_state(w, s):
    for name in STATE_SCALARS_HEAD:
        w.f64(s[name])
    for name in STATE_VECTORS:
        w.f64s(s[name])
    for name in STATE_SCALARS_TAIL:
        w.f64(s[name])


def _read_stats(r):
    return dict(fitness=r.f64(), generations=r.u32(), evaluations=r.u32(), solve_us=r.u32())


# ---------------------------------------------------------------------------------------------- JSON

def _reject_constant(name):
    raise WireError("decode", f"invalid JSON: {name} is not a number")


def _json_object(payload):
    try:
        value = json.loads(bytes(payload).decode("utf-8"), parse_constant=_reject_constant)
    except WireError:
        raise
    except (UnicodeDecodeError, ValueError) as e:
        raise WireError("decode", f"invalid JSON: {e}") from None
    if not isinstance(value, dict):
        raise WireError("decode", "invalid JSON: expected an object")
    return value


def _field(obj, name, kind, context=""):
    where = f"{context}{name}"
    if name not in obj:
        raise WireError("decode", f"invalid JSON: missing field `{where}`")
    return _check(obj[name], kind, where)


def _check(v, kind, where):
    bad = WireError("decode", f"invalid JSON: `{where}` is not a {kind}")
    if kind == "f64":
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise bad
        v = float(v)
        if not math.isfinite(v):
            raise WireError("decode", f"invalid JSON: `{where}` is out of range")
        return v
    if kind in ("u32", "u64"):
        limit = 1 << (32 if kind == "u32" else 64)
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < limit:
            raise bad
        return v
    if kind == "bool":
        if not isinstance(v, bool):
            raise bad
        return v
    if kind == "string":
        if not isinstance(v, str):
            raise bad
        return v
    if kind in ("[f64]", "[bool]"):
        if not isinstance(v, list):
            raise bad
        return [_check(x, kind[1:-1], f"{where}[{i}]") for i, x in enumerate(v)]
    raise AssertionError(kind)


def _json_state(obj):
    if not isinstance(obj, dict):
        raise WireError("decode", "invalid JSON: `state` is not an object")
    s = {name: _field(obj, name, "f64", "state.") for name in STATE_SCALARS_HEAD + STATE_SCALARS_TAIL}
    s.update({name: _field(obj, name, "[f64]", "state.") for name in STATE_VECTORS})
    return s


def _dumps(message):
    return json.dumps(message, allow_nan=False, separators=(",", ":")).encode("utf-8")


# ---------------------------------------------------------------------------------------------- checks

def _first_non_finite(named_values):
    for name, v in named_values:
        if not math.isfinite(v):
            return name
    return None


def _state_values(s):
    for name in STATE_SCALARS_HEAD + STATE_SCALARS_TAIL:
        yield f"state.{name}", s[name]
    for name in STATE_VECTORS:
        for i, v in enumerate(s[name]):
            yield f"state.{name}[{i}]", v


def _reply_values(m):
    for name in ("tau_d", "tau_r", "k_cmd", "k_desired", "theta_r_desired"):
        for i, v in enumerate(m[name]):
            yield f"{name}[{i}]", v
    if m.get("stats") is not None:
        yield "stats.fitness", m["stats"]["fitness"]


# ---------------------------------------------------------------------------------------------- messages

def decode_step_request(payload, json_encoded=False, joints=None):
    """Decodes and validates a StepRequest, as ``codec::decode_request`` does.

    Checks, in the Rust order: structure (``decode``), finiteness (``non_finite``), ``version``, one entry per
    joint in every vector (``length``; the joint count is ``joints`` or else ``len(state.q)``), and ``dt > 0``
    (``decode``). The error carries the request's seq when it was readable, else 0.
    """
    if len(payload) > MAX_PAYLOAD:
        raise WireError("decode", f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    if json_encoded:
        obj = _json_object(payload)
        m = dict(version=_field(obj, "version", "u32"), run=_field(obj, "run", "string"),
                 seq=_field(obj, "seq", "u64"), t=_field(obj, "t", "f64"), dt=_field(obj, "dt", "f64"),
                 contact=_field(obj, "contact", "bool"))
        if "state" not in obj:
            raise WireError("decode", "invalid JSON: missing field `state`")
        m["state"] = _json_state(obj["state"])
    else:
        r = Reader(payload)
        m = dict(version=r.u32(), run=r.string(), seq=r.u64(), t=r.f64(), dt=r.f64(), contact=r.bool())
        m["state"] = _read_state(r)
        r.finish(m)
    bad = _first_non_finite([("t", m["t"]), ("dt", m["dt"])]) or _first_non_finite(_state_values(m["state"]))
    if bad:
        raise WireError("non_finite", f"{bad} is not finite")
    seq = m["seq"]
    if m["version"] != VERSION:
        raise WireError("version", f"protocol version {m['version']} is not supported (expected {VERSION})", seq)
    n = len(m["state"]["q"]) if joints is None else joints
    if n == 0:
        raise WireError("length", "the state has no joints", seq)
    for name in STATE_VECTORS:
        got = len(m["state"][name])
        if got != n:
            raise WireError("length", f"{name} has {got} entries, expected {n} (one per joint)", seq)
    if not m["dt"] > 0.0:
        raise WireError("decode", f"dt must be > 0, got {m['dt']}", seq)
    return m


def encode_step_request(m, json_encoded=False):
    """Encodes a StepRequest dict (what the orchestrator sends; used by tests and tools)."""
    if json_encoded:
        return _dumps(m)
    w = Writer()
    w.u32(m["version"])
    w.string(m["run"])
    w.u64(m["seq"])
    w.f64(m["t"])
    w.f64(m["dt"])
    w.bool(m["contact"])
    _write_state(w, m["state"])
    return w.bytes()


def encode_step_reply(m, json_encoded=False):
    """Encodes a StepReply dict; a non-finite number raises WireError("non_finite")."""
    bad = _first_non_finite(_reply_values(m))
    if bad:
        raise WireError("non_finite", f"{bad} is not finite", m["seq"])
    if json_encoded:
        return _dumps({k: m[k] for k in ("version", "seq") + REPLY_VECTORS + ("stats",) if k in m})
    w = Writer()
    w.u32(m["version"])
    w.u64(m["seq"])
    w.f64s(m["tau_d"])
    w.bools(m["brake"])
    w.f64s(m["tau_r"])
    w.f64s(m["k_cmd"])
    w.f64s(m["k_desired"])
    w.f64s(m["theta_r_desired"])
    stats = m.get("stats")
    w.bool(stats is not None)
    if stats is not None:
        w.f64(stats["fitness"])
        w.u32(stats["generations"])
        w.u32(stats["evaluations"])
        w.u32(stats["solve_us"])
    return w.bytes()


def decode_step_reply(payload, json_encoded=False):
    """Decodes a StepReply (structure only; in JSON the optional fields may be missing)."""
    if json_encoded:
        obj = _json_object(payload)
        m = dict(version=_field(obj, "version", "u32"), seq=_field(obj, "seq", "u64"))
        for name in REPLY_VECTORS:
            if name in obj or name not in ("k_desired", "theta_r_desired"):
                m[name] = _field(obj, name, "[bool]" if name == "brake" else "[f64]")
        m["stats"] = obj.get("stats")
        return m
    r = Reader(payload)
    m = dict(version=r.u32(), seq=r.u64(), tau_d=r.f64s(), brake=r.bools(), tau_r=r.f64s(), k_cmd=r.f64s(),
             k_desired=r.f64s(), theta_r_desired=r.f64s())
    m["stats"] = r.option(lambda: _read_stats(r))
    return r.finish(m)


def decode_stiffness_sample(payload, json_encoded=False):
    """Decodes a StiffnessSample ``{version, run, seq, t, k_actual, k_desired}``."""
    if json_encoded:
        obj = _json_object(payload)
        return dict(version=_field(obj, "version", "u32"), run=_field(obj, "run", "string"),
                    seq=_field(obj, "seq", "u64"), t=_field(obj, "t", "f64"),
                    k_actual=_field(obj, "k_actual", "[f64]"), k_desired=_field(obj, "k_desired", "[f64]"))
    r = Reader(payload)
    m = dict(version=r.u32(), run=r.string(), seq=r.u64(), t=r.f64(), k_actual=r.f64s(), k_desired=r.f64s())
    return r.finish(m)


def encode_error_reply(m, json_encoded=False):
    """Encodes an ErrorReply ``{version, seq, code, message}``."""
    if json_encoded:
        return _dumps({k: m[k] for k in ("version", "seq", "code", "message")})
    w = Writer()
    w.u32(m["version"])
    w.u64(m["seq"])
    w.string(m["code"])
    w.string(m["message"])
    return w.bytes()


def decode_error_reply(payload, json_encoded=False):
    """Decodes an ErrorReply ``{version, seq, code, message}``."""
    if json_encoded:
        obj = _json_object(payload)
        return dict(version=_field(obj, "version", "u32"), seq=_field(obj, "seq", "u64"),
                    code=_field(obj, "code", "string"), message=_field(obj, "message", "string"))
    r = Reader(payload)
    m = dict(version=r.u32(), seq=r.u64(), code=r.string(), message=r.string())
    return r.finish(m)


def loopback_config(zenoh, listen=(), connect=()):
    """A Zenoh config for loopback use: peer mode, multicast scouting off, the given endpoints."""
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return conf


WORKED_EXAMPLE = dict(version=1, seq=7, tau_d=[0.5, -0.25], brake=[True, False], tau_r=[0.0, 1.5],
                      k_cmd=[3000.0, 1250.0], k_desired=[3000.0, 1250.0], theta_r_desired=[27.5, 10.0],
                      stats=dict(fitness=0.125, generations=5, evaluations=80, solve_us=950))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.parse_args()
    raw = encode_step_reply(WORKED_EXAMPLE)
    print(f"StepReply worked example, {len(raw)} bytes:")
    for i in range(0, len(raw), 16):
        print(" ".join(f"{b:02x}" for b in raw[i:i + 16]))
    assert decode_step_reply(raw) == WORKED_EXAMPLE


if __name__ == "__main__":
    main()
