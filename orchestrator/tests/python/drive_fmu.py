"""Drive this project's FMUs with FMPy's FMI 3.0 API and compare them with a recorded run,
bit for bit.

    python3 drive_fmu.py validate X.fmu [Y.fmu ...]     # fmpy.validation: no problem
    python3 drive_fmu.py fluid fluid.fmu run.mcap N     # the fluid, N steps
    python3 drive_fmu.py solid solid.fmu run.mcap N     # the solid, N steps
    python3 drive_fmu.py mapper mapper.fmu run.mcap N   # the mapper, N replies

fluid: the porosity is the mapper's first reply in the log (the rigid dam's: every later
porosity the fluid was sent must equal it); the fluid steps with the recorded (t, dt); its
pressure after N steps must equal the recorded fluid's, every bit.
solid: the loads (node pressure and drag) are the recorded ones, set before each recorded
step; the node positions after N steps must equal the recorded solid's, every bit.
mapper: the recorded solid mesh and fluid fields (with their mesh versions) are set as
recorded; its porosity at its N-th reply must equal the recorded mapper's, every bit.
Prints one line per check; exits 1 on any difference.
"""

import json
import os
import sys

import cbor2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from read_log import calls_and_replies as logged_messages  # noqa: E402

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi3 import FMU3Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402


def messages(log):
    """(role, "call" | "reply", decoded CBOR) of the log's calls and replies, in file order."""
    for topic, data in logged_messages(log):
        parts = topic.strip("/").split("/")
        yield parts[0], parts[-1], cbor2.loads(data)


def f64(value):
    return np.frombuffer(value["data"], "<f8")


def bits_equal(a, b):
    a, b = np.ascontiguousarray(a, "<f8"), np.ascontiguousarray(b, "<f8")
    return a.shape == b.shape and np.array_equal(a.view("<u8"), b.view("<u8"))


class Fmu:
    def __init__(self, path, name):
        self.md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.slave = FMU3Slave(
            guid=self.md.guid,
            unzipDirectory=extract(path),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.slave.instantiate()

    def size(self, name):
        v = next(v for v in self.md.modelVariables if v.name == name)
        n = 1
        for d in v.dimensions:
            n *= d.start if d.variable is None else self.slave.getUInt64([d.variable.valueReference])[0]
        return int(n)

    def get(self, name):
        return np.array(self.slave.getFloat64([self.vr[name]], self.size(name)))

    def set(self, name, values):
        self.slave.setFloat64([self.vr[name]], list(values))


def calls_and_replies(log, role):
    """The role's calls, each with its reply."""
    pending, pairs = [], []
    for r, kind, m in messages(log):
        if r != role:
            continue
        if kind == "call":
            pending.append(m["call"])
        else:
            pairs.append((pending.pop(0), m))
    return pairs


def check_params(fmu, call):
    params = json.loads(fmu.slave.getString([fmu.vr["parameters"]])[0])
    same = params == call["params"]
    print(f"parameters: the FMU's equal the recorded instantiate's: {same}")
    return same


OUTPUT = {"fluid": "pressure", "solid": "nodes", "mapper": "porosity"}


def drive(role, path, log, n_steps):
    """Replay the role's recorded calls into the FMU; compare its output after n_steps steps
    (the mapper, which does not step: at its n_steps-th reply with the output)."""
    pairs = calls_and_replies(log, role)
    fmu = Fmu(path, role)
    name = OUTPUT[role]
    ok = True
    first_porosity = None
    if role == "fluid":
        for r, kind, m in messages(log):
            if r == "mapper" and kind == "reply" and "porosity" in m.get("ok", {}).get("values", {}):
                first_porosity = f64(m["ok"]["values"]["porosity"])
                break
        assert first_porosity is not None, "no mapper reply with a porosity in the log"
    steps, gets, compared, start = 0, 0, False, None
    for call, reply in pairs:
        op = call["op"]
        if op == "instantiate":
            ok &= check_params(fmu, call)
        elif op == "enter_initialization":
            fmu.slave.enterInitializationMode(startTime=call["start_time"], stopTime=call["stop_time"])
        elif op == "exit_initialization":
            fmu.slave.exitInitializationMode()
            if role != "mapper":
                # What the output was at the start: a comparison of values that never
                # changed would prove little.
                start = fmu.get(name)
        elif op == "set":
            for var, value in call["values"].items():
                if value["kind"] in ("field", "indices"):
                    version = f"{value['location']}_mesh_version"
                    if version in fmu.vr:
                        fmu.slave.setUInt64([fmu.vr[version]], [value["mesh_version"]])
                if role == "fluid" and var == "porosity":
                    if not bits_equal(f64(value), first_porosity):
                        print("the log sets another porosity than the mapper's first: not a rigid dam")
                        return False
                    fmu.set(var, first_porosity)
                elif value["kind"] == "field":
                    fmu.set(var, f64(value))
                elif value["kind"] == "indices":
                    data = np.frombuffer(value["data"], "<u4")
                    fmu.slave.setUInt32([fmu.vr[var]], [int(i) for i in data])
                else:
                    raise SystemExit(f"{role}: a recorded set of {var} ({value['kind']}) is not replayed here")
        elif op == "do_step":
            if steps == n_steps:
                break
            fmu.slave.doStep(call["t"], call["dt"])
            steps += 1
        elif op == "get" and name in reply.get("ok", {}).get("values", {}):
            gets += 1
            if role == "mapper" and start is None:
                start = fmu.get(name)
            if (role == "mapper" and gets == n_steps) or (role != "mapper" and steps == n_steps):
                mine, theirs = fmu.get(name), f64(reply["ok"]["values"][name])
                same = bits_equal(mine, theirs)
                diff = int(np.count_nonzero(mine != theirs)) if mine.shape == theirs.shape else -1
                moved = int(np.count_nonzero(theirs != start)) if start is not None else -1
                when = f"at its reply {gets}" if role == "mapper" else f"after {steps} steps"
                print(f"{role} {name} {when}: {theirs.size} values ({moved} changed since"
                      f" the start), bit for bit: {same} (differing: {diff})")
                ok &= moved != 0
                ok &= same
                compared = True
                break
    if not compared:
        print(f"{role}: the log has no {n_steps} steps followed by a get of {name} to compare with")
        return False
    fmu.slave.terminate()
    fmu.slave.freeInstance()
    return ok


def main(argv):
    what = argv[1]
    if what == "validate":
        ok = True
        for path in argv[2:]:
            problems = validate_fmu(path)
            print(f"{os.path.basename(path)}: {len(problems)} problems")
            for p in problems:
                print(f"  {p}")
            ok &= not problems
        return 0 if ok else 1
    path, log, n = argv[2], argv[3], int(argv[4])
    return 0 if drive(what, path, log, n) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
