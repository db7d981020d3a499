"""The stateful fuzzer: hypothesis generates FMI 2.0 co-simulation call sequences and checks
every answer against the oracle (dev/fuzz_oracle.py).

Each sequence drives three instances of one FMU in a driver process (fuzz_process.py):
- A, the instance under attack, which receives every generated call;
- T, its twin, which receives only the calls A accepted. After every call A and T must
  hold the same values bit for bit: a refused call changed nothing, an accepted one is
  deterministic;
- D, a donor with other parameters, whose serialised state is offered to A as a blob
  "from an instance with other parameters"; after A accepts it, A must step like D.
Blobs of the other models (made once per driver) are offered too, as are mutated blobs.

Checked after every call: no crash, no sanitizer report, no hang (fuzz_process.py); the
status the oracle allows; a message with every refusal (where the FMU logs them); no
non-finite value; A equal to T. After an accepted doStep of a linear model: the result of
an independent zero-order hold (scipy's expm on the Python model's A, B).
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, rule

import fuzz_values as fv
from flexlink.runtime.errors import ParameterError
from fuzz_oracle import DISCARD, ERROR, OK, TIME_TOLERANCE, Phase, Rules

A, T, D, F = 0, 1, 2, 3  # instance slots in the driver: attacked, twin, donor, foreign
TWIN_STATES = 32          # T's state slot = A's + 32
DONOR_STATE, FOREIGN_STATE = 60, 61
SLOTS = st.integers(0, 3)  # A's state slots


def hexf(value: float) -> str:
    return float(value).hex()


def finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


class Snapshot:
    """Every variable of an instance and its time, exactly as the driver printed them."""

    def __init__(self, reals: list[str], integers: list[str], time: str | None):
        self.reals, self.integers, self.time = reals, integers, time

    def key(self):
        return (tuple(self.reals), tuple(self.integers), self.time)

    def real_values(self) -> list[float]:
        return [float.fromhex(v) for v in self.reals]

    def __repr__(self):
        return f"Snapshot(time={self.time}, reals={self.reals}, integers={self.integers})"


class Recorded:
    """What an FMU state (in a slot or a blob) must restore."""

    def __init__(self, snapshot: Snapshot, phase: Phase, time: float, benign: bool, parameters: dict,
                 origin: str = "own", trusted: bool = True, classes: dict | None = None):
        self.snapshot, self.phase, self.time, self.benign = snapshot, phase, time, benign
        self.parameters = dict(parameters)
        self.classes = dict(classes or {})  # the oracle's class of each parameter value
        self.origin = origin      # own, donor, foreign
        self.trusted = trusted    # False for a mutated blob: its content is unknown


class FmiSequences(RuleBasedStateMachine):
    """Subclassed per FMU by `machine_for`; `target` is a fuzz_targets.Target."""

    target = None

    # --- driver plumbing ---------------------------------------------------------------

    def call(self, line: str):
        return self.target.driver.call(line)

    def fail(self, message: str):
        raise AssertionError(f"{self.target.name}: {message}\n" + self.target.driver.reproducer())

    def snapshot(self, instance: int) -> Snapshot:
        interface = self.target.interface
        reals = [str(v.value_reference) for v in interface.variables if v.type == "Real"]
        integers = [str(v.value_reference) for v in interface.variables if v.type == "Integer"]
        real_reply = self.call(f"getreal {instance} {len(reals)} {' '.join(reals)}")
        integer_reply = self.call(f"getint {instance} {len(integers)} {' '.join(integers)}") if integers else None
        time = None
        if self.rules.has_time_status:
            time_reply = self.call(f"status {instance} real 2")
            time = time_reply.fields[0] if time_reply.status == OK else time_reply.name
        if real_reply.status != OK or (integer_reply and integer_reply.status != OK):
            if self.rules.strict_getters or self.phase != Phase.INSTANTIATED:
                self.fail(f"reading every variable of instance {instance} was refused "
                          f"({real_reply.name}, {real_reply.log})")
        return Snapshot(real_reply.fields, integer_reply.fields if integer_reply else [], time)

    def on_both(self, line: str, allowed: set[int], what: str):
        """Sends `line` to A, checks its status, and to T when A accepted it. Returns A's reply."""
        reply = self.call(line.format(i=A))
        if reply.status not in allowed:
            self.fail(f"{what}: {line.format(i=A)} returned {reply.name}, allowed "
                      f"{sorted(self.rules.names(allowed))}; log {reply.log}")
        if reply.status != OK:
            self.check_refusal_logged(reply, what)
            self.refused += 1
        else:
            twin = self.call(line.format(i=T))
            if twin.status != reply.status:
                self.fail(f"{what}: the twin answered {twin.name} to the call A accepted "
                          f"({reply.name}); log {twin.log}")
        self.flush_deferred(allowed)
        self.check_twins(what)
        return reply

    def flush_deferred(self, allowed: set[int]):
        """Where a refusal may be reported later (by the next doStep), a doStep with h = -1
        takes it from both instances, so that A and T go on alike."""
        if self.rules.deferred_refusals and self.rules.refused() - {OK} <= allowed - {OK}:
            for instance in (A, T):
                reply = self.call(f"dostep {instance} {hexf(self.time)} {hexf(-1.0)} 0")
                if reply.status == OK:
                    self.fail(f"fmi2DoStep with h = -1 returned fmi2OK on instance {instance}")

    def check_refusal_logged(self, reply, what):
        if self.rules.logs_refusals(self.logging) and not reply.log:
            self.fail(f"{what}: refused with {reply.name} and no log message")

    def check_twins(self, what: str):
        a, t = self.snapshot(A), self.snapshot(T)
        if a.key() != t.key():
            why = (f"A restored {self.hidden_mutation}, which showed the same values as the original "
                   "blob that T restored: A accepted corrupt content it did not show"
                   if self.hidden_mutation else "T never saw A's refused calls and received the "
                   "accepted ones")
            self.fail(f"after {what}, the instance differs from its twin ({why}):\n  A {a}\n  T {t}")
        values = a.real_values()
        if not finite(values):
            names = [v.name for v in self.target.interface.variables if v.type == "Real"]
            bad = [n for n, v in zip(names, values) if not math.isfinite(v)]
            self.fail(f"after {what}, variables {bad} are not finite (with fmi2OK)")
        self.last = a

    # --- the sequence's model of the FMU -------------------------------------------------

    @initialize()
    def start(self):
        self.rules: Rules = self.target.rules
        self.target.driver.begin()
        self.target.sequences += 1
        self.refused = 0
        self.logging = True
        self.states: dict[int, Recorded] = {}
        self.blobs: list[tuple[bytes, Recorded]] = []
        self.lenient = False  # after A took a visibly mutated state: only crash/twin/finite checks
        self.hidden_mutation = None  # the mutated blob A holds while it looks like T's original
        self.instantiate()
        self.make_donor()

    def instantiate(self):
        for instance, name in ((A, "A"), (T, "T")):
            reply = self.call(f"inst {instance} {self.target.library} {name} 1")
            if reply.fields != ["0"]:
                self.fail(f"fmi2Instantiate returned NULL for instance {instance}")
        self.phase = Phase.INSTANTIATED
        self.time = 0.0
        self.tolerance = None
        self.parameters = {v.name: v.start for v in self.target.interface.parameters}
        self.parameter_classes: dict[str, str] = {}
        self.inputs = {v.name: ("moderate", v.start) for v in self.target.interface.inputs}
        self.time_since_start = 0.0
        self.benign_history = True  # no doubtful parameter, tolerance or state so far
        self.check_twins("fmi2Instantiate")

    def make_donor(self):
        """D: the same model with other (valid) parameters, stepped a little, its state saved."""
        donor = self.target.donor_parameters
        self.call(f"inst {D} {self.target.library} D 1")
        for line in [f"setup {D} 0 0 0x0p+0 0 0", f"enter {D}"] + [
                self.set_line(D, self.target.interface[name], value) for name, value in donor.items()] + [
                f"exit {D}"] + [self.set_line(D, v, 0.1) for v in self.target.interface.inputs] + [
                f"dostep {D} 0x0p+0 {hexf(0.01)} 0", f"getstate {D} {DONOR_STATE}"]:
            if self.call(line).status not in (None, OK):
                self.fail(f"the donor instance refused {line}")
        size = int(self.call(f"sersize {D} {DONOR_STATE}").fields[0])
        blob = bytes.fromhex(self.call(f"serialize {D} {DONOR_STATE} {size}").fields[0])
        parameters = {**{v.name: v.start for v in self.target.interface.parameters}, **donor}
        record = Recorded(self.snapshot(D), Phase.STEPPING, 0.01, False, parameters, origin="donor")
        self.blobs.append((blob, record))
        for blob, record in self.target.foreign_blobs:
            self.blobs.append((blob, record))

    def teardown(self):
        driver = self.target.driver
        if driver.process is None or driver.dirty:
            return  # after a finding the driver is restarted, not cleaned
        for line in ([f"freestate {A} {slot}" for slot in self.states]
                     + [f"freestate {T} {slot + TWIN_STATES}" for slot in self.states]
                     + [f"freestate {D} {DONOR_STATE}"]):
            reply = driver.call(line)
            if reply.status != OK:
                self.fail(f"cleaning up: {line} returned {reply.name}; log {reply.log}")
        for instance in (A, T, D):
            driver.call(f"free {instance}")

    def set_line(self, instance, variable, value) -> str:
        if variable.type == "Integer":
            return f"setint {instance} 1 {variable.value_reference} {int(value)}"
        return f"setreal {instance} 1 {variable.value_reference} {hexf(value)}"

    @property
    def benign(self) -> bool:
        """Whether a normal doStep must succeed now: plausible parameters, tolerance and
        inputs, a state reached only by valid steps, and no more time than the rules vouch for."""
        return (not self.lenient and not self.rules.deferred_refusals and self.benign_history
                and self.phase == Phase.STEPPING
                and all(c == "moderate" for c, _ in self.inputs.values())
                and self.rules.benign_parameters(self.parameter_classes)
                and self.time_since_start <= self.rules.benign_duration)

    # --- lifecycle rules ----------------------------------------------------------------------

    @rule(tolerance=st.one_of(st.none(), st.sampled_from((1e-6, 1e-8, 0.5, 1e-300, 0.0, -1.0, math.nan, math.inf))),
          start=st.sampled_from((0.0, 0.0, 1.5, -2.0, 1e6, 1e308, math.nan, math.inf)),
          stop=st.one_of(st.none(), st.sampled_from((10.0, -5.0, math.nan))))
    def setup_experiment(self, tolerance, start, stop):
        line = (f"setup {{i}} {int(tolerance is not None)} {hexf(tolerance or 0.0)} {hexf(start)} "
                f"{int(stop is not None)} {hexf(stop if stop is not None else 0.0)}")
        allowed = self.rules.setup(self.phase, tolerance, start, stop)
        if self.lenient:
            allowed = {OK, DISCARD, ERROR}
        reply = self.on_both(line, allowed, "fmi2SetupExperiment")
        if reply.status == OK:
            self.time = start
            self.tolerance = tolerance
            if tolerance is not None and not 1e-10 <= tolerance <= 1e-3:
                self.benign_history = False

    @rule()
    def enter_initialization(self):
        reply = self.on_both("enter {i}", self.any_if_lenient(self.rules.enter(self.phase)),
                             "fmi2EnterInitializationMode")
        if reply.status == OK:
            self.phase = Phase.INITIALIZATION

    @rule()
    def exit_initialization(self):
        allowed = self.rules.exit(self.phase, self.target.interface, self.parameters, self.parameter_classes)
        reply = self.on_both("exit {i}", self.any_if_lenient(allowed), "fmi2ExitInitializationMode")
        if reply.status == OK and self.phase == Phase.INITIALIZATION:
            self.phase = Phase.STEPPING
            self.time_since_start = 0.0
            self.check_usable_after_exit()

    def check_usable_after_exit(self):
        """A linear model that passed exitInitializationMode must step: its transition
        matrix exists for every finite parameter set it accepted (an unusable parameter
        set must be refused here, naming the parameter)."""
        if not self.target.linear or self.lenient or self.rules.deferred_refusals:
            return  # (a deferred refusal leaves the phase unknown to the machine)
        starts = [self.parameters[n] for n in self.target.interface.state_starts]
        if max(map(abs, starts)) > 1e6:
            return
        saved = {name: self.inputs[name] for name in self.inputs}
        line = f"dostep {{i}} {hexf(self.time)} {hexf(1e-3)} 0"
        zero_inputs = " ".join(f"{v.value_reference} {hexf(0.0)}" for v in self.target.interface.inputs)
        n = len(self.target.interface.inputs)
        self.on_both(f"setreal {{i}} {n} {zero_inputs}", {OK}, "setting the inputs to 0")
        self.inputs = {name: ("moderate", 0.0) for name in saved}
        before = self.last
        reply = self.on_both(line, {OK}, "the first 1 ms step after exitInitializationMode accepted "
                             f"the parameters {self.doubtful_parameters()}")
        self.after_step(reply, before, 1e-3)

    def doubtful_parameters(self) -> dict:
        return {name: self.parameters[name] for name, c in self.parameter_classes.items() if c != "default"}

    @rule()
    def terminate(self):
        reply = self.on_both("term {i}", self.any_if_lenient(self.rules.terminate(self.phase)), "fmi2Terminate")
        if reply.status == OK:
            self.phase = Phase.TERMINATED

    @rule()
    def reset(self):
        reply = self.on_both("reset {i}", {OK}, "fmi2Reset")
        if reply.status == OK:
            self.phase = Phase.INSTANTIATED
            self.time = 0.0
            self.tolerance = None
            self.parameters = {v.name: v.start for v in self.target.interface.parameters}
            self.parameter_classes = {}
            self.inputs = {v.name: ("moderate", v.start) for v in self.target.interface.inputs}
            self.benign_history = True
            self.lenient = False
            self.hidden_mutation = None

    @rule()
    def free_and_instantiate(self):
        for slot in list(self.states):
            self.call(f"freestate {A} {slot}")
            self.call(f"freestate {T} {slot + TWIN_STATES}")
        self.states = {}
        self.call(f"free {A}")
        self.call(f"free {T}")
        self.lenient = False
        self.hidden_mutation = None
        self.instantiate()

    @rule(probe=st.sampled_from(("%s%s%s%s%n", "%x%x%x%d", "100%")), refused=st.sampled_from(
        ("setreal {i} 1 4096 0x1p+0", "setup {i} 0 0x0p+0 nan 0 0x0p+0", "dostep {i} 0x0p+0 -0x1p+0 0")))
    def format_probe(self, probe, refused):
        """An instance whose name is a printf format makes a refused call, so its name goes
        into a log message: the message must show the name, not format with it."""
        reply = self.call(f"inst {F} {self.target.library} {probe} 1")
        if reply.fields != ["0"]:
            self.fail(f"fmi2Instantiate of an instance named {probe!r} returned NULL")
        self.call(refused.format(i=F))
        self.call(f"free {F}")

    @rule(on=st.booleans(), categories=st.lists(st.sampled_from(("logAll", "logStatusError", "logNoSuch",
                                                                   "%s%s%n")), max_size=3))
    def debug_logging(self, on, categories):
        allowed = self.rules.debug_logging(categories)
        reply = self.on_both(f"debug {{i}} {int(on)} {len(categories)} {' '.join(categories)}".rstrip(),
                             allowed, "fmi2SetDebugLogging")
        if reply.status == OK:
            self.logging = self.rules.logging_after(on, categories)

    # --- values -------------------------------------------------------------------------

    def any_if_lenient(self, allowed: set[int]) -> set[int]:
        return {OK, DISCARD, ERROR} if self.lenient else allowed

    @rule(data=st.data())
    def set_parameter(self, data):
        variable = data.draw(st.sampled_from(self.target.interface.parameters), label="parameter")
        kind, value = data.draw(fv.parameter_values(variable), label="value")
        wrong_type = data.draw(st.integers(0, 9), label="wrong_type") == 0
        if wrong_type:
            # an Integer through fmi2SetReal or a Real through fmi2SetInteger: refused
            line = (f"setreal {{i}} 1 {variable.value_reference} {hexf(float(value))}" if variable.type == "Integer"
                    else f"setint {{i}} 1 {variable.value_reference} 1")
            self.on_both(line, self.rules.refused(), f"setting {variable.name} through the wrong type")
            return
        if kind != "non-finite" and variable.problem(value) is not None:
            kind = "invalid"
        allowed = self.any_if_lenient(self.rules.set_parameter(self.phase, kind))
        line = self.set_line("{i}", variable, value)
        reply = self.on_both(line, allowed, f"setting parameter {variable.name} = {value!r} ({kind})")
        if reply.status == OK:
            self.parameters[variable.name] = value
            self.parameter_classes[variable.name] = kind

    @rule(data=st.data())
    def set_inputs(self, data):
        chosen = {v.name: data.draw(fv.inputs, label=v.name) for v in self.target.interface.inputs}
        pairs = " ".join(f"{self.target.interface[n].value_reference} {hexf(v)}" for n, (_, v) in chosen.items())
        allowed = self.any_if_lenient(self.rules.set_inputs(self.phase, [c for c, _ in chosen.values()]))
        reply = self.on_both(f"setreal {{i}} {len(chosen)} {pairs}", allowed,
                             f"setting inputs {chosen}")
        if reply.status == OK:
            self.inputs = chosen

    @rule(data=st.data())
    def set_wrong_variable(self, data):
        """An unknown value reference, an output or a local, possibly next to a good input:
        the whole call is refused and nothing changes."""
        interface = self.target.interface
        others = [v for v in interface.variables if v.causality in ("output", "local")]
        bad = data.draw(st.one_of(st.sampled_from((0, 3, 99, 4096, 2**32 - 1)),
                                  st.sampled_from([v.value_reference for v in others])), label="bad vr")
        good = data.draw(st.booleans(), label="with a good input")
        pairs = [(interface.inputs[0].value_reference, 0.125)] if good else []
        pairs.append((bad, 1.0))
        text = " ".join(f"{vr} {hexf(v)}" for vr, v in pairs)
        self.on_both(f"setreal {{i}} {len(pairs)} {text}", self.rules.refused(), f"fmi2SetReal of value reference {bad}")

    @rule(references=st.lists(st.sampled_from((0, 3, 99, 4096, 2**32 - 1, 1, 10, 20, 111)), min_size=1, max_size=3),
          integer=st.booleans())
    def get_values(self, references, integer):
        interface = self.target.interface
        by_reference = {v.value_reference: v for v in interface.variables}
        wanted = "Integer" if integer else "Real"
        good = all(r in by_reference and by_reference[r].type == wanted for r in references)
        command = "getint" if integer else "getreal"
        allowed = {OK} if good else self.rules.refused()
        if good and not self.rules.strict_getters and self.phase == Phase.INSTANTIATED:
            allowed = {OK, ERROR}
        reply = self.on_both(f"{command} {{i}} {len(references)} {' '.join(map(str, references))}",
                             self.any_if_lenient(allowed), f"{command} of {references}")
        if reply.status == OK and integer is False:
            if not finite(float.fromhex(v) for v in reply.fields):
                self.fail(f"{command} of {references} returned non-finite values {reply.fields} with fmi2OK")

    @rule(which=st.sampled_from(("setbool", "setstring", "getbool", "getstring")), count=st.integers(0, 2))
    def boolean_or_string(self, which, count):
        """The models have no Boolean or String variable."""
        values = {"setbool": " 1", "setstring": " 2573", "getbool": "", "getstring": ""}[which]
        items = " ".join(f"{vr}{values}" for vr in (1, 10)[:count])
        allowed = self.any_if_lenient(self.rules.boolean_or_string(self.phase, which, count))
        self.on_both(f"{which} {{i}} {count} {items}".rstrip(), allowed, f"{which} of {count} variables")

    # --- stepping ---------------------------------------------------------------------------

    @rule(step=fv.step_sizes, offset=fv.time_offsets, no_set=st.booleans())
    def do_step(self, step, offset, no_set):
        step_class, h = step
        offset_class, delta = offset
        if offset_class == "rounding":
            t = self.time + delta * max(1.0, abs(self.time))
        else:
            t = self.time + delta if math.isfinite(delta) else delta
        if not (math.isfinite(t) and abs(t - self.time) <= TIME_TOLERANCE * max(1.0, abs(self.time))):
            offset_class = "mismatch"
        elif offset_class == "mismatch":
            offset_class = "rounding"  # a small offset at a large time is within the tolerance
        if offset_class != "mismatch" and not math.isfinite(t + h):
            step_class = "refused"  # its end overflows: no OK with an infinite time
        benign = self.benign and step_class == "normal" and offset_class != "mismatch"
        allowed = self.any_if_lenient(self.rules.do_step(self.phase, step_class, offset_class, benign))
        before = self.last
        reply = self.on_both(f"dostep {{i}} {hexf(t)} {hexf(h)} {int(no_set)}", allowed,
                             f"fmi2DoStep(t = {t!r}, h = {h!r}) [{step_class}, {offset_class}"
                             f"{', must succeed: every earlier step was valid and the inputs moderate' if benign else ''}]")
        if reply.status == OK:
            self.after_step(reply, before, h, t)

    @rule(count=st.integers(1, 20), h=st.sampled_from((1e-3, 1e-2, 5e-2)))
    def run_steps(self, count, h):
        """A stretch of ordinary stepping, as a master runs between its other calls."""
        for _ in range(count):
            if self.phase != Phase.STEPPING:
                return
            benign = self.benign
            allowed = self.any_if_lenient(self.rules.do_step(self.phase, "normal", "exact", benign))
            before = self.last
            reply = self.on_both(f"dostep {{i}} {hexf(self.time)} {hexf(h)} 0", allowed,
                                 f"fmi2DoStep(t = {self.time!r}, h = {h!r})"
                                 f"{' [must succeed: every earlier step was valid and the inputs moderate]' if benign else ''}")
            if reply.status != OK:
                return
            self.after_step(reply, before, h, self.time)

    def after_step(self, reply, before: Snapshot, h: float, t: float | None = None):
        t = self.time if t is None else t
        self.time = t + h
        if not math.isfinite(self.time):
            self.fail(f"doStep(t = {t!r}, h = {h!r}) answered OK with an infinite end time")
        self.time_since_start += h
        if self.rules.has_time_status and not self.lenient:
            reported = float.fromhex(self.last.time)
            if reported != self.time:
                self.fail(f"after an accepted doStep(t = {t!r}, h = {h!r}) the last successful time is "
                          f"{reported!r}, not {self.time!r}")
        if self.target.linear and not self.lenient:
            self.check_linear_step(before, self.last, h)

    def check_linear_step(self, before: Snapshot, after: Snapshot, h: float):
        """The step against x(t+h) = Phi x + Gamma u from scipy's expm of the Python model's
        A and B (built independently of the C code from the same parameters)."""
        interface = self.target.interface
        reals = [v for v in interface.variables if v.type == "Real"]
        value_of = {v.name: x for v, x in zip(reals, before.real_values())}
        after_of = {v.name: x for v, x in zip(reals, after.real_values())}
        try:
            model = self.target.model_class({name: value_of[name] for name in self.parameters})
        except ParameterError:
            return
        outputs = [v.name for v in interface.outputs]
        x = np.array([value_of[n] for n in outputs])
        u = np.array([value_of[v.name] for v in interface.inputs])
        new = np.array([after_of[n] for n in outputs])
        a, b = model.a, model.b
        with np.errstate(all="ignore"):
            derivative = a @ x + b @ u
        norm = np.abs(a).sum(axis=1).max() * h
        if not (norm <= 1e3):
            # too long a step for the reference: it must at least move a state that moves
            with np.errstate(all="ignore"):
                moving = np.abs(derivative).max() * min(h, 1.0) > 1e-6 * max(1.0, np.abs(x).max())
            if moving and np.array_equal(new, x):
                self.fail(f"doStep(h = {h!r}) returned fmi2OK with the state unchanged at {x.tolist()}, "
                          f"though x' = {derivative.tolist()} there")
            return
        n, m = a.shape[0], b.shape[1]
        augmented = np.zeros((n + m, n + m))
        augmented[:n, :n], augmented[:n, n:] = a * h, b * h
        with np.errstate(all="ignore"):
            exp = scipy.linalg.expm(augmented)
            expected = exp[:n, :n] @ x + exp[:n, n:] @ u
        if not np.all(np.isfinite(expected)):
            return
        scale = max(1.0, np.abs(x).max(), np.abs(expected).max(), np.abs(u).max() * h)
        error = np.abs(new - expected).max()
        if error > 1e-9 * scale:
            self.fail(f"doStep(h = {h!r}) from {x.tolist()} with u = {u.tolist()} gave {new.tolist()}; "
                      f"the zero-order hold gives {expected.tolist()} (error {error:.3g})")

    # --- statuses and unsupported calls ------------------------------------------------------

    @rule(which=st.sampled_from(("status", "real", "integer", "boolean", "string")),
          kind=st.sampled_from((0, 1, 2, 3, 7)))
    def get_status(self, which, kind):
        allowed = self.any_if_lenient(self.rules.status(which, kind))
        reply = self.on_both(f"status {{i}} {which} {kind}", allowed, f"fmi2Get{which.capitalize()}Status({kind})")
        if reply.status == OK and not self.lenient:
            self.rules.check_status_value(self, which, kind, reply.fields[0])

    @rule(which=st.sampled_from(("cancel", "derivatives")))
    def unsupported(self, which):
        if which == "cancel":
            self.on_both("cancel {i}", self.any_if_lenient(self.rules.cancel()), "fmi2CancelStep")
            return
        reply = self.call(f"derivatives {A} 1")
        expected = self.rules.derivatives()
        statuses = [int(s) for s in [reply.status, *reply.fields]]
        if expected is None:
            expected = statuses if all(s in (DISCARD, ERROR) for s in statuses) else "refusals"
        if statuses != expected and not self.lenient:
            self.fail(f"the derivative calls returned {[reply.status, *reply.fields]}, expected {expected}")
        self.call(f"derivatives {T} 1")  # refused alike: T takes them too, for deferred refusals
        self.flush_deferred(self.rules.refused())
        self.check_twins("the derivative calls")

    # --- FMU states -------------------------------------------------------------------------

    def record(self, origin="own") -> Recorded:
        # While lenient the oracle may not know A's phase or time (a forged but valid state
        # can carry another phase), so neither does a state saved then.
        return Recorded(self.last, self.phase, self.time, self.benign_history, self.parameters, origin,
                        trusted=not self.lenient, classes=self.parameter_classes)

    def on_slot(self, command: str, slot: int, allowed: set[int], what: str, extra: str = ""):
        """A state call on A with A's slot and, when accepted, on T with T's slot."""
        reply = self.call(f"{command} {A} {slot}{extra}")
        if reply.status not in allowed:
            self.fail(f"{what}: returned {reply.name}, allowed {sorted(self.rules.names(allowed))}; log {reply.log}")
        if reply.status != OK:
            self.check_refusal_logged(reply, what)
        else:
            twin = self.call(f"{command} {T} {slot + TWIN_STATES}{extra}")
            if twin.status != reply.status:
                self.fail(f"{what}: the twin answered {twin.name} where A answered {reply.name}")
        self.flush_deferred(allowed)
        self.check_twins(what)
        return reply

    def get_state_into(self, slot):
        reply = self.on_slot("getstate", slot, {OK}, f"fmi2GetFMUstate into slot {slot}")
        self.states[slot] = self.record()
        return reply

    @rule(slot=SLOTS)
    def save_state(self, slot):
        self.get_state_into(slot)

    @rule(slot=SLOTS)
    def restore_state(self, slot):
        record = self.states.get(slot)
        if record is None and not self.rules.null_states:
            return
        if record is None:
            self.on_slot("setstate", slot, self.rules.refused(), f"fmi2SetFMUstate of the empty slot {slot}")
            return
        allowed = {OK} if record.trusted and record.origin == "own" else {OK} | self.rules.refused()
        before = self.last
        reply = self.call(f"setstate {A} {slot}")
        if reply.status not in self.any_if_lenient(allowed):
            self.fail(f"fmi2SetFMUstate of a {record.origin} state returned {reply.name}; log {reply.log}")
        if reply.status != OK:
            self.check_refusal_logged(reply, "fmi2SetFMUstate")
            self.flush_deferred(allowed)
            self.check_twins(f"a refused fmi2SetFMUstate of a {record.origin} state")
            return
        self.call(f"setstate {T} {slot + TWIN_STATES}")
        self.flush_deferred(allowed)
        self.settle(record, before, f"fmi2SetFMUstate of a {record.origin} state")

    def settle(self, record: Recorded, before: Snapshot, what: str):
        """After A (and T) answered fmi2OK to restoring `record`: a foreign state must have
        changed nothing (its refusal is reported later), an unchanged instance took a
        deferred refusal, anything else is adopted."""
        a = self.snapshot(A)
        if record.origin == "foreign" or (self.rules.deferred_refusals and not record.trusted
                                          and a.key() == before.key()):
            if a.key() != before.key():
                self.fail(f"after {what}, the instance changed from\n  {before}\nto\n  {a}")
            self.check_twins(what)
            return
        if not record.trusted:
            self.lenient = True
            self.check_twins(what)
            return
        self.adopt(record, what)

    def adopt(self, record: Recorded, what: str, hidden: str | None = None):
        """A accepted the state `record` describes: it must hold exactly the recorded values.
        `hidden` names the mutation of a blob that changed none of them."""
        self.hidden_mutation = hidden
        a = self.snapshot(A)
        self.last = a
        if record.trusted and a.key() != record.snapshot.key():
            self.fail(f"after {what}, the instance holds\n  {a}\nnot the saved\n  {record.snapshot}")
        if not record.trusted:
            self.lenient = True
        self.check_twins(what)
        self.phase, self.time = record.phase, record.time
        self.parameters = dict(record.parameters)
        self.parameter_classes = dict(record.classes)
        self.benign_history = record.benign and record.trusted
        if record.origin == "donor" and record.trusted:
            self.parameter_classes = {name: "plausible" for name in self.target.donor_parameters}
            self.check_like_donor()

    def check_like_donor(self):
        """A with the donor's state must step exactly as the donor does from that state."""
        h = 1e-3
        self.call(f"setstate {D} {DONOR_STATE}")
        donor = self.call(f"dostep {D} {hexf(self.time)} {hexf(h)} 0")
        before = self.last
        reply = self.on_both(f"dostep {{i}} {hexf(self.time)} {hexf(h)} 0", {donor.status},
                             "a doStep from the donor's state (the donor's own doStep answered "
                             f"{donor.name})")
        if reply.status == OK:
            expected = self.snapshot(D)
            if expected.key() != self.last.key():
                self.fail(f"from the donor's state, A stepped to\n  {self.last}\nthe donor to\n  {expected}")
            self.after_step(reply, before, h)

    @rule(slot=SLOTS)
    def free_state(self, slot):
        if slot not in self.states and not self.rules.null_states:
            return  # see PythonRules.null_states
        self.on_slot("freestate", slot, {OK}, f"fmi2FreeFMUstate of slot {slot}")
        self.states.pop(slot, None)

    @rule(slot=SLOTS, size_change=st.sampled_from((0, 0, 0, -1, 1, -10**6)))
    def serialize(self, slot, size_change):
        record = self.states.get(slot)
        if record is None and not self.rules.null_states:
            return
        reply = self.on_slot("sersize", slot, {OK} if record else self.rules.refused(), f"fmi2SerializedFMUstateSize({slot})")
        if record is None or reply.status != OK:
            return
        size = int(reply.fields[0])
        if size <= 0:
            self.fail(f"fmi2SerializedFMUstateSize gave {size} bytes")
        asked = max(size + size_change, 0)
        allowed = {OK} if asked == size else ({OK} | self.rules.refused() if asked > size else self.rules.refused())
        reply = self.on_slot("serialize", slot, allowed, f"fmi2SerializeFMUstate({slot}, {asked} bytes)",
                             f" {asked}")
        if reply.status == OK:
            blob = bytes.fromhex(reply.fields[0]) if reply.fields and reply.fields[0] else b""
            self.blobs.append((blob[:size], record))

    @rule(data=st.data(), slot=SLOTS)
    def deserialize(self, data, slot):
        if not self.blobs:
            return
        index = data.draw(st.integers(0, len(self.blobs) - 1), label="blob")
        blob, record = self.blobs[index]
        mutation = data.draw(st.one_of(st.none(), fv.mutations), label="mutation")
        reseal = data.draw(st.booleans(), label="reseal checksum") if mutation else False
        offered = blob
        if mutation is not None:
            offered = fv.mutate(blob, mutation)
            resealed = fv.reseal(offered, self.target.crc_position(blob)) if reseal else offered
            reseal, offered = resealed != offered, resealed
        mutated = offered != blob
        what = (f"fmi2DeSerializeFMUstate of a {record.origin} blob"
                f"{f' mutated by {mutation}' + (' and resealed' if reseal else '') if mutated else ''}")
        if record.origin == "foreign":
            allowed = self.rules.refused()
        elif record.origin == "donor" or mutated:
            allowed = {OK} | self.rules.refused()
        else:
            allowed = {OK}
        hex_blob = offered.hex()
        reply = self.call(f"deserialize {A} {slot} {hex_blob}".rstrip())
        if reply.status not in self.any_if_lenient(allowed):
            self.fail(f"{what}: returned {reply.name}, allowed {sorted(self.rules.names(allowed))}; log {reply.log}")
        if reply.status != OK:
            self.check_refusal_logged(reply, what)
            self.check_twins(what)
            return
        self.target.accepted_mutations += mutated
        if self.rules.deferred_refusals or record.origin == "foreign":
            # T takes the same call; restoring it is checked by restore_state (settle)
            self.call(f"deserialize {T} {slot + TWIN_STATES} {offered.hex()}".rstrip())
            self.flush_deferred(allowed)
            self.states[slot] = Recorded(record.snapshot, record.phase, record.time, record.benign,
                                         record.parameters, record.origin, trusted=record.trusted and not mutated,
                                         classes=record.classes)
            self.check_twins(what)
            return
        # The twin gets the unmutated blob: if A's state then differs in behaviour from T's,
        # A accepted corrupt content that it did not show.
        twin = self.call(f"deserialize {T} {slot + TWIN_STATES} {blob.hex()}".rstrip())
        if twin.status != OK:
            self.fail(f"{what}: the twin refused the unmutated blob ({twin.log})")
        self.states[slot] = Recorded(record.snapshot, record.phase, record.time, record.benign,
                                     record.parameters, record.origin, trusted=record.trusted and not mutated,
                                         classes=record.classes)
        self.check_twins(what)
        if mutated:
            # A resealed blob is a forged valid state: its hidden fields (the AMM's integrator
            # memory) may differ legitimately, so only an unsealed mutation must be a no-op.
            self.hidden_mutation_check(slot, offered, what, record.trusted and not reseal)

    def hidden_mutation_check(self, slot: int, offered: bytes, what: str, record_trusted: bool):
        """A mutated blob was accepted: restore it in A and the original in T. If they hold
        the same values, the mutation must not change anything later either (the twin
        checks that from here on); if they differ, T takes the mutated blob too and the rest
        of the sequence only checks crashes, finiteness and determinism."""
        reply = self.call(f"setstate {A} {slot}")
        if reply.status != OK:
            self.check_refusal_logged(reply, "fmi2SetFMUstate of an accepted mutated blob")
            self.states.pop(slot, None)
            self.call(f"freestate {A} {slot}")
            self.call(f"freestate {T} {slot + TWIN_STATES}")
            self.check_twins(f"the refused fmi2SetFMUstate after {what}")
            return
        self.call(f"setstate {T} {slot + TWIN_STATES}")
        a, t = self.snapshot(A), self.snapshot(T)
        if a.key() == t.key() and self.states[slot].trusted is False and record_trusted:
            record = self.states[slot]
            self.states[slot] = Recorded(record.snapshot, record.phase, record.time, record.benign,
                                         record.parameters, record.origin, trusted=True, classes=record.classes)
            self.adopt(self.states[slot], f"fmi2SetFMUstate after {what} (no value changed)",
                       hidden=what.replace("fmi2DeSerializeFMUstate of ", ""))
            return
        self.lenient = True
        if self.call(f"deserialize {T} {slot + TWIN_STATES} {offered.hex()}").status != OK or \
                self.call(f"setstate {T} {slot + TWIN_STATES}").status != OK:
            self.fail(f"the twin refused the mutated blob A accepted ({what})")
        self.check_twins(f"fmi2SetFMUstate after {what}")

