#!/usr/bin/env python3
"""A component of the rockfill-dam co-simulation written in Python, from schemas/WIRE.md alone.

It is the linear-ODE test component (tests/src/lib.rs has the Rust twin): n independent
equations dx_i/dt = -a x_i + c u_i, one explicit Euler step per do_step,
    x_i <- x_i + dt * (-a * x_i + c * u_i) + perturb,
with x_i(0) = x0 + i * x0_slope. The end-to-end test runs it under the orchestrator in place
of a Rust component and checks its answer bit for bit.

Needs: eclipse-zenoh==1.10.2, cbor2, numpy (pip install -r requirements.txt).
Usage (the orchestrator appends these): ode_component.py --run RUN --role ROLE --connect EP,
with the role's bus password in the environment variable DAM_BUS_PASSWORD (schemas/WIRE.md,
"Security").
"""

import argparse
import json
import os
import sys

import cbor2
import numpy as np
import zenoh

PROTOCOL_VERSION = 1
PARAMS = {"n", "a", "c", "x0", "x0_slope", "perturb", "crash_after_steps"}

# The FMI state machine of WIRE.md: which calls each state allows.
ALLOWED = {
    "instantiate": {"created"},
    "enter_initialization": {"instantiated"},
    "exit_initialization": {"initialization"},
    "set": {"initialization", "step_mode"},
    "get": {"initialization", "step_mode", "failed"},
    "do_step": {"step_mode"},
    "get_state": {"initialization", "step_mode", "failed"},
    "set_state": {"step_mode", "failed"},
    "terminate": {"created", "instantiated", "initialization", "step_mode", "failed"},
}


class ComponentError(Exception):
    def __init__(self, kind, message):
        super().__init__(message)
        self.kind = kind
        self.message = message


def field(data, location="grid_cells"):
    arr = np.ascontiguousarray(data, dtype="<f8")
    return {"kind": "field", "location": location, "mesh_version": 0, "components": 1, "data": arr.tobytes()}


class OdeComponent:
    def __init__(self):
        self.state = "created"
        self.time = 0.0
        self.p = None
        self.x = None
        self.u = None
        self.steps = 0

    def describe(self):
        var = lambda name, causality, kind, location, desc: {
            "name": name, "causality": causality, "kind": kind, "location": location,
            "unit": "1", "components": 1, "description": desc,
        }
        return {
            "type": "info", "name": "ode-component-python", "version": "0.1.0", "role": "ode",
            "variables": [
                var("u", "input", "field", "grid_cells", "coupling input"),
                var("x", "output", "field", "grid_cells", "state"),
                var("steps", "output", "i64", "scalar", "do_step calls"),
            ],
            "can_get_and_set_state": False, "needs_fixed_step": False,
        }

    def call(self, call):
        op = call.get("op")
        if op == "describe":
            return self.describe()
        if op not in ALLOWED:
            raise ComponentError("protocol", f"unknown op `{op}`")
        if self.state not in ALLOWED[op]:
            raise ComponentError("out_of_order", f"`{op}` is not allowed in state {self.state}")
        return getattr(self, "op_" + op)(call)

    def op_instantiate(self, call):
        params = call["params"]
        unknown = set(params) - PARAMS
        if unknown:
            raise ComponentError("bad_parameter", f"unknown field `{sorted(unknown)[0]}`")
        p = {"n": 1, "x0_slope": 0.0, "perturb": 0.0, "crash_after_steps": None, **params}
        for key in ("a", "c", "x0"):
            if key not in p:
                raise ComponentError("bad_parameter", f"missing field `{key}`")
        self.p = p
        n = int(p["n"])
        # Same arithmetic as the Rust twin: x0 + i * x0_slope in float64.
        self.x = float(p["x0"]) + np.arange(n, dtype="<f8") * float(p["x0_slope"])
        self.u = np.zeros(n)
        self.state = "instantiated"
        return {"type": "done"}

    def op_enter_initialization(self, call):
        self.time = float(call["start_time"])
        self.state = "initialization"
        return {"type": "done"}

    def op_exit_initialization(self, call):
        self.state = "step_mode"
        return {"type": "done"}

    def op_set(self, call):
        values = call["values"]
        for name, v in values.items():
            if name != "u":
                raise ComponentError("unknown_variable", f"`{name}`")
            if v.get("kind") != "field" or v.get("location") != "grid_cells":
                raise ComponentError("bad_value", "`u` takes a field on grid_cells")
            data = np.frombuffer(v["data"], dtype="<f8")
            if data.size != self.x.size:
                raise ComponentError("bad_value", f"`u` needs {self.x.size} values, got {data.size}")
            if not np.all(np.isfinite(data)):
                raise ComponentError("bad_value", f"`u` has a non-finite value at index {int(np.argmin(np.isfinite(data)))}")
        self.u = np.frombuffer(values["u"]["data"], dtype="<f8").copy() if "u" in values else self.u
        return {"type": "done"}

    def op_get(self, call):
        out = {}
        for name in call["names"]:
            if name == "x":
                out[name] = field(self.x)
            elif name == "u":
                out[name] = field(self.u)
            elif name == "steps":
                out[name] = {"kind": "i64", "value": self.steps}
            else:
                raise ComponentError("unknown_variable", f"`{name}`")
        return {"type": "values", "values": out}

    def op_do_step(self, call):
        t, dt = float(call["t"]), float(call["dt"])
        if not dt > 0:
            raise ComponentError("bad_value", f"dt = {dt} must be > 0")
        if abs(t - self.time) > 1e-9 * max(1.0, abs(t)):
            raise ComponentError("out_of_order", f"do_step from t = {t} s but the component is at t = {self.time} s")
        a, c = float(self.p["a"]), float(self.p["c"])
        # Operation for operation the Rust step: x + dt * (-a * x + c * u) + perturb.
        self.x = self.x + dt * (-a * self.x + c * self.u) + float(self.p["perturb"])
        self.steps += 1
        self.time = t + dt
        return {"type": "step", "time_reached": self.time, "early_return": False, "substeps": 1, "note": ""}

    def op_get_state(self, call):
        raise ComponentError("other", "this component cannot save its state")

    def op_set_state(self, call):
        raise ComponentError("other", "this component cannot restore a state")

    def op_terminate(self, call):
        self.state = "terminated"
        return {"type": "done"}


def handle(component, payload):
    seq = 0
    try:
        msg = cbor2.loads(payload)
        seq = int(msg.get("seq", 0))
        if msg.get("v") != PROTOCOL_VERSION:
            raise ComponentError("protocol", f"protocol version {msg.get('v')} is not the supported version {PROTOCOL_VERSION}")
        ok = component.call(msg["call"])
        return cbor2.dumps({"v": PROTOCOL_VERSION, "seq": seq, "ok": ok})
    except ComponentError as e:
        return cbor2.dumps({"v": PROTOCOL_VERSION, "seq": seq, "error": {"kind": e.kind, "message": e.message}})
    except Exception as e:  # a malformed message must not kill the component
        return cbor2.dumps({"v": PROTOCOL_VERSION, "seq": seq, "error": {"kind": "protocol", "message": repr(e)}})


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--role", default="ode")
    ap.add_argument("--connect", action="append", default=[])
    ap.add_argument("--listen", action="append", default=[])
    args = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps(args.connect))
    conf.insert_json5("listen/endpoints", json.dumps(args.listen))
    # Join as the zenoh user named after the role, with the password the orchestrator put
    # in the environment (never on the command line); fail at once if refused.
    password = os.environ.get("DAM_BUS_PASSWORD")
    if not password:
        print(f"{args.role}: no password in DAM_BUS_PASSWORD (schemas/WIRE.md, Security)", file=sys.stderr)
        sys.exit(2)
    conf.insert_json5("transport/auth/usrpwd/user", json.dumps(args.role))
    conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    if args.connect:
        conf.insert_json5("connect/exit_on_failure", "true")
        conf.insert_json5("connect/timeout_ms", "10000")
    session = zenoh.open(conf)

    def on_master(sample):
        if sample.kind == zenoh.SampleKind.DELETE:
            print(f"{args.role}: the orchestrator is gone; exiting", file=sys.stderr)
            os._exit(4)

    watch = session.liveliness().declare_subscriber(f"dam/{args.run}/orchestrator/alive", on_master)
    token = session.liveliness().declare_token(f"dam/{args.run}/{args.role}/alive")
    queryable = session.declare_queryable(f"dam/{args.run}/{args.role}/rpc")
    component = OdeComponent()
    while component.state != "terminated":
        # The `with` block finalises the query as soon as it is answered: the master's
        # zenoh then knows no other reply is coming.
        with queryable.recv() as query:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            query.reply(query.key_expr, handle(component, payload))
    token.undeclare()
    watch.undeclare()
    session.close()


if __name__ == "__main__":
    main()
