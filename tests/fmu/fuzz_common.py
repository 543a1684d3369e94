"""What the FMI 2.0 and FMI 3.0 call-sequence fuzzes share (fmi2_state_machine.py,
fmi3_state_machine.py): the fixed budget and Hypothesis settings, the run's statistics and call
digest, the summary, the check of log messages, the plant's variables as the models see them,
the strategies of values, step sizes, log categories and damaged serialized states.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.internal.conjecture import providers
from hypothesis.internal.constants_ast import Constants

from hydrocyl.fmu.fmi3 import event_indicator_value_references, time_value_reference
from hydrocyl.fmu.header import LOG_CATEGORIES, value_references
from hydrocyl.fmu.model import (CONTROLLER_MODEL, PLANT_MODEL, SCENARIO_SIGNALS_MODEL,
                                FmuModel)

# fmi2Status and fmi3Status have the same values
OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
CATEGORY_STATUS = {"logEvents": OK, "logStatusWarning": WARNING, "logStatusDiscard": DISCARD,
                   "logStatusError": ERROR, "logStatusFatal": FATAL,
                   "logStatusPending": PENDING}
CATEGORIES = tuple(name for name, _ in LOG_CATEGORIES)



def sequences(default: int) -> int:
    """The budget: HYDROCYL_FUZZ_SEQUENCES sequences, else the fuzz's default."""
    return int(os.environ.get("HYDROCYL_FUZZ_SEQUENCES", default))


SEQUENCES = sequences(300)   # (the FMI 2.0 fuzz's)
STEPS = int(os.environ.get("HYDROCYL_FUZZ_STEPS", "40"))

# ---- the model under test, as the state machines see it ---------------------------------------

@dataclass(frozen=True)
class Tuning:
    """What a fuzz knows of a model beyond its table. sensible: the range of a settable Real's
    ordinary values (else: factors 0.5 to 2 on its default); step_inputs: the inputs a stretch of
    steps sets, with their values (else: every input, ordinary values); round_trip: the inputs
    of the steps between storing and restoring a state (else: their defaults); within: the
    bounds (numbers or parameter names) a normal start keeps a start value in; intermediate:
    the values of step_inputs an FMI 3.0 intermediate update sets (else round_trip's)."""
    sensible: dict = field(default_factory=dict)
    step_inputs: dict | None = None
    round_trip: tuple | None = None
    within: dict = field(default_factory=dict)
    intermediate: tuple | None = None


class FuzzModel:
    """A model the fuzzes drive (its table: the one its FMU's modelDescription.xml is made from,
    which the fixtures check against the FMU's), its FMI 2.0 budget of sequences and the
    variables that select its FMI 2.0 and FMI 3.0 FMUs."""

    def __init__(self, model: FmuModel, tuning: Tuning, sequences: int, fmu_variable: str,
                 fmu3_variable: str):
        table = model.table
        self.identifier = model.identifier
        self.table = table
        self.tuning = tuning
        self.sequences = sequences
        self.fmu_variable, self.fmu3_variable = fmu_variable, fmu3_variable
        self.model_exchange = table.provides_model_exchange
        self.variables = table.variables
        self.vr = value_references(table)
        self.name_of = {vr: name for name, vr in self.vr.items()}
        # the Real inputs and parameters (set with fmi2SetReal, fmi3SetFloat64), with their
        # defaults
        self.settable = {v.name: v.start for v in self.variables
                         if v.causality != "output" and not v.discrete}
        # the Integer, Boolean and Enumeration parameters (FMI 2.0: fmi2SetInteger for an
        # Enumeration)
        self.discrete = {v.name: v for v in self.variables if v.discrete}
        # value reference -> FMI 2.0 type (the derivatives der(x) are Real)
        self.type_of = {vr: self.discrete[name].type if name in self.discrete else "Real"
                        for name, vr in self.vr.items()}
        self.start_values = self.settable | {name: v.start for name, v in self.discrete.items()}
        self.parameters = {v.name for v in self.variables if v.causality == "parameter"}
        # the integrator's states: always finite
        self.state_outputs = tuple(v.name for v in self.variables if v.state)
        self.outputs = table.output_names()
        inputs = table.input_names()
        given = tuning.step_inputs or {}
        self.step_inputs = tuple(given or inputs)
        self.step_values = st.tuples(*[given[name] if name in given else self.sensible(name)
                                       for name in self.step_inputs])
        self.round_trip = tuning.round_trip or tuple(self.settable[n] for n in self.step_inputs)
        # some value references that are not of a settable Real: unknown, outputs, discrete
        self.not_settable = (999, self.vr[self.outputs[0]], self.vr[self.outputs[-1]],
                             self.vr[next(iter(self.discrete))])
        self.unknown_vrs = tuple(sorted({0, max(self.vr.values()) + 1, 999, 2**31, 2**32 - 1}
                                        - set(self.vr.values())))
        self.any_vr = st.one_of(st.sampled_from(sorted(self.vr.values())),
                                st.sampled_from(self.unknown_vrs))
        # strategies
        self.settable_names = st.sampled_from(sorted(self.settable))
        # value references of the discrete parameters, one or two of them: the calls of the
        # other types get these as often as any value references (of which few are theirs)
        self.discrete_vrs = st.lists(st.sampled_from(sorted(self.vr[n] for n in self.discrete)),
                                     min_size=1, max_size=2)
        self.start_parameters = st.dictionaries(self.settable_names, st.floats(0.8, 1.25),
                                                max_size=3)
        # the discrete parameters a normal start sets: one, now and then, to a value it takes
        # (every item of an enumeration, both of a Boolean), so that the runs visit them and
        # still reach the deeper states
        choices = [(name, value) for name, v in self.discrete.items()
                   for value in ([value for _, value in v.items] if v.type == "Enumeration"
                                 else [0, 1] if v.type == "Boolean" else [v.start])]
        self.start_discrete = st.lists(st.sampled_from(choices), max_size=1).map(dict)
        # FMI 3.0: time and the event indicators have value references too
        self.time_vr = time_value_reference()
        self.indicator_vrs = tuple(sorted(event_indicator_value_references(table).values()))
        self.n_states, self.n_indicators = len(self.state_outputs), len(self.indicator_vrs)
        self.known_vrs3 = tuple(sorted(self.vr.values())) + (self.time_vr,) + self.indicator_vrs
        self.unknown_vrs3 = tuple(sorted({max(self.known_vrs3) + 1, 999, 2000, 2**31, 2**32 - 1}
                                         - set(self.known_vrs3)))
        self.any_vr3 = st.one_of(st.sampled_from(self.known_vrs3),
                                 st.sampled_from(self.unknown_vrs3))
        self.not_settable3 = (999, self.vr[self.outputs[0]], self.time_vr,
                              *self.indicator_vrs[:1], self.vr[next(iter(self.discrete))])
        self.intermediate = dict(zip(self.step_inputs, tuning.intermediate or self.round_trip))
        # a Real parameter, which an intermediate update must not set
        self.a_parameter = next(v.name for v in self.variables
                                if v.causality == "parameter" and not v.discrete)
        # (names, values) of settable Reals
        self.assignments = st.lists(self.settable_names, min_size=1, max_size=3,
                                    unique=True).flatmap(
            lambda names: st.tuples(st.just(names), st.tuples(*[self.value_for(n)
                                                                 for n in names])))

    def __repr__(self) -> str:
        return self.identifier

    def discrete_allowed(self, name: str, value: int) -> bool:
        """Whether the FMU takes ``value`` for the discrete parameter ``name`` (a Boolean: any,
        every value but 0 is true)."""
        variable = self.discrete[name]
        if variable.type == "Boolean":
            return True
        try:
            variable.value_of(value)
        except ValueError:
            return False
        return True

    def discrete_stored(self, name: str, value: int) -> int:
        """What the FMU holds after setting ``value`` (a Boolean: 0 or 1)."""
        return int(value != 0) if self.discrete[name].type == "Boolean" else value

    def parameters_valid(self, values: dict[str, float]) -> bool:
        """What exiting initialization mode demands: the checks and relations of the model's
        table, as the Python side checks them, and the relations of the start values, which
        only the FMU checks."""
        parameters = {name: values[name] for name in self.parameters}
        try:
            self.table.check_parameters(parameters)
        except ValueError:
            return False
        return all(relation.holds(parameters) for relation in self.table.relations
                   if relation.start)

    def sensible(self, name: str):
        """Ordinary values of the settable Real ``name``."""
        if name in self.tuning.sensible:
            return st.floats(*self.tuning.sensible[name])
        start = self.settable[name]
        return st.floats(0.5, 2.0).map(lambda f: start * f if start else f - 1.0)

    def value_for(self, name: str):
        """The values a fuzz sets on the settable Real ``name``: mostly ordinary ones."""
        start = self.settable[name]
        scale = abs(start) if start else 1.0
        sensible = self.sensible(name)
        return st.one_of(sensible, sensible, sensible, sensible, st.sampled_from(ODD_REALS),
                         st.sampled_from((scale * 1e6, -scale)))

    def start_values_of(self, factors: dict[str, float]) -> dict[str, float]:
        """Start values from factors on the defaults (start_parameters), the tuning's start
        values kept within their bounds."""
        values = {name: self.settable[name] * factor if self.settable[name] else factor - 1.0
                  for name, factor in factors.items()}
        merged = self.settable | values
        for name, (low, high) in self.tuning.within.items():
            bound = [merged[b] if isinstance(b, str) else b for b in (low, high)]
            values[name] = min(max(merged[name], bound[0]), bound[1])
        return values


ODD_REALS = (math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, 5e-324, 0.0, -1.0)
valve_signals = st.floats(-1.0, 1.0)
forces = st.sampled_from((0.0, 0.0, 500.0, -2e4, 1e12, 1e300))   # N
# the models of the generic FMI layer: the plant (the fuzzes' full budget), the controller and
# the scenario signals (a smaller one: the same generic layer under other models)
PLANT_FUZZ = FuzzModel(PLANT_MODEL, Tuning(
    sensible={"U": (-1.5, 1.5), "F_d": (-3e4, 3e4)}, step_inputs={"U": valve_signals,
                                                                 "F_d": forces},
    round_trip=(0.5, 0.0), within={"y_start": (0.0, "H")}, intermediate=(0.25, 150.0)),
    SEQUENCES, "HYDROCYL_FUZZ_FMU", "HYDROCYL_FUZZ_FMU3")
FUZZ_MODELS = (
    PLANT_FUZZ,
    FuzzModel(CONTROLLER_MODEL, Tuning(),
              int(os.environ.get("HYDROCYL_FUZZ_CONTROLLER_SEQUENCES", 40)),
              "HYDROCYL_FUZZ_CONTROLLER_FMU", "HYDROCYL_FUZZ_CONTROLLER_FMU3"),
    FuzzModel(SCENARIO_SIGNALS_MODEL, Tuning(),
              int(os.environ.get("HYDROCYL_FUZZ_SCENARIO_SEQUENCES", 40)),
              "HYDROCYL_FUZZ_SCENARIO_FMU", "HYDROCYL_FUZZ_SCENARIO_FMU3"))


@dataclass
class Snapshot:
    """What an FMU state holds, as a model sees it."""
    mode: str
    time: float
    values: dict[str, float]

    def copy(self) -> "Snapshot":
        return Snapshot(self.mode, self.time, dict(self.values))


# the values a fuzz sets on a discrete parameter: every enumeration's items, some that are none
discrete_values = st.sampled_from((0, 1, 2, 1, 0, -1, 3, 2**31 - 1, -2**31))


# ---- statistics, summary, log messages -------------------------------------------------------

class Statistics:
    """What a run of sequences did: calls counted by status, function, outcome ("function
    status") and the model's state at the call, and a digest of every call in order (function,
    state, result; no addresses), which is the same whenever the same sequences are run."""

    def __init__(self):
        self.sequences = 0
        self.calls = 0
        self.statuses: Counter[str] = Counter()
        self.functions: Counter[str] = Counter()
        self.outcomes: Counter[str] = Counter()
        self.states_seen: Counter[str] = Counter()
        self.digest = hashlib.sha256()

    def record(self, function: str, mode: str | None, result: str | None) -> None:
        """One call: mode None when no instance was given, result None when there is none."""
        self.calls += 1
        self.functions[function] += 1
        if mode is not None:
            self.states_seen[mode] += 1
        if result is not None:
            self.outcomes[f"{function} {result}"] += 1
        self.digest.update(f"{function} {mode} {result};".encode())


def summary_of(stats: Statistics, *, fmu: Path, all_states, functions,
               violation: str | None) -> dict:
    """The run's counts; violation: the first failed check, None if none."""
    return {
        "fmu": str(fmu),
        "sequences": stats.sequences,
        "calls": stats.calls,
        "max_calls_per_sequence": STEPS,
        "statuses": dict(stats.statuses),
        "calls_per_state": dict(stats.states_seen),
        "states_not_reached": sorted(set(all_states) - set(stats.states_seen)),
        "functions_not_called": sorted(set(functions) - set(stats.functions)),
        "outcomes": dict(sorted(stats.outcomes.items())),
        "call_digest": stats.digest.hexdigest(),
        "violation": violation,
    }


def write_summary(summary: dict, path: Path, title: str, key: str | None = None) -> None:
    """The summary to path (JSON; with a key: as that entry of the file's object, the others
    kept) and a line of it to stdout."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if key is not None:
        summary = {**(json.loads(path.read_text()) if path.exists() else {}), key: summary}
    path.write_text(json.dumps(summary, indent=2) + "\n")
    summary = summary if key is None else summary[key]
    print(f"\n{title}: {summary['sequences']} sequences, {summary['calls']} calls, statuses "
          f"{summary['statuses']}, calls per state {summary['calls_per_state']}, states not "
          f"reached {summary['states_not_reached']}, functions not called "
          f"{summary['functions_not_called']}, call digest {summary['call_digest'][:16]}, "
          f"{summary['violation'] or 'no violation'} ({path})")


def violation_of(error: Exception) -> str:
    """The first line of a failed check, for the summary."""
    return f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"


def check_log(messages, enabled, function: str, status: int | None, *,
              printf_format: bool) -> None:
    """Messages of one call: in known categories that are enabled, with the category's status
    (logAll: any), safe as a printf format if the standard makes them one (FMI 2.0; FMI 3.0's
    are plain text); a call that returned Error, Warning or Discard must have said why, in the
    category of that status, when it is enabled."""
    for m in messages:
        assert m.category in CATEGORIES, f"{function} logged in unknown category {m}"
        assert enabled(m.category), f"{function} logged in disabled category {m}"
        if m.category != "logAll":
            assert m.status == CATEGORY_STATUS[m.category], f"{function}: {m}"
        if printf_format:   # a logger may pass the message to printf: only escaped '%' in it
            assert "%" not in m.text.replace("%%", ""), f"{function}: message is no safe " \
                f"printf format: {m.text!r}"
    for code, category in ((ERROR, "logStatusError"), (WARNING, "logStatusWarning"),
                           (DISCARD, "logStatusDiscard")):
        if status == code and enabled(category):
            assert any(m.status == code for m in messages), \
                f"{function} returned {STATUS_NAMES[code]} without a message"


# ---- strategies ------------------------------------------------------------------------------

SLOTS = 2
slot = st.sampled_from((0, 0, 0, 1))   # mostly the first instance, sometimes a second



step_sizes = st.sampled_from((1e-3, 1e-3, 1e-3, 1e-2, 1e-2, 0.1, 1e-7, 1.0, 10.0, 0.0, -1e-3,
                              1e-300, 5e-324, 1e300, math.nan, math.inf, -math.inf))
point_offsets = st.sampled_from(("match", "match", "match", "rounding", "ahead", "behind", "nan",
                                 "inf"))
category_lists = st.lists(st.sampled_from(CATEGORIES + ("logFoo", "", "%s%s%s%n", "100%", None)),
                          max_size=4)
step_counts = st.integers(1, 20)
then_actions = st.sampled_from(("continue", "continue", "terminate"))
serial_sizes = st.sampled_from(("exact", "exact", "exact", "short", "long", "zero"))
damages = st.sampled_from(("none", "none", "none", "truncate", "extend", "flip", "random", "empty",
                           "null"))
state_refs = st.sampled_from(("null", "own", "own", "own", "freed", "foreign", "magic",
                              "other_instance"))


def communication_point(offset: str, time: float) -> float:
    """The currentCommunicationPoint a master passes for the FMU's time (point_offsets)."""
    return {"match": time, "rounding": time + 1e-12 * max(1.0, abs(time)),
            "ahead": time + 1e-3, "behind": time - 1.0, "nan": math.nan, "inf": math.inf}[offset]


def step_valid(point: float, h: float, time: float) -> bool:
    """A step the FMU must take: finite, positive, from its time (the master's clock may differ
    from the FMU's by rounding)."""
    return (math.isfinite(point) and math.isfinite(h) and h > 0
            and abs(point - time) <= 1e-9 * max(1.0, abs(time)))


def damaged(data: bytes, damage: str, position: int) -> tuple[bytes, bool]:
    """The serialized state after damage (damages; "null" passes no buffer and leaves the bytes
    as they are), and whether it is still intact."""
    if damage == "truncate":
        return data[:position % max(1, len(data))], False
    if damage == "extend":
        return data + b"\0" * (1 + position % 16), False
    if damage == "flip":
        i = position % len(data)
        return data[:i] + bytes([data[i] ^ (1 << position % 8)]) + data[i + 1:], False
    if damage == "random":
        return bytes((position * 7919 + 13 * i) % 251 for i in range(len(data))), False
    if damage == "empty":
        return b"", False
    return data, True


def arguments(**strategies):
    """The strategies of a call's arguments, for a rule that runs one of several calls."""
    def attach(method):
        method.strategies = strategies
        return method
    return attach


def run_one_of(data, methods, model: FuzzModel) -> None:
    """Draw one of the methods (made with arguments) and its arguments (a strategy given as a
    function: of the model), and call it."""
    method = data.draw(st.sampled_from(methods), label="call")
    method(**{name: data.draw(strategy(model) if callable(strategy) else strategy, label=name)
              for name, strategy in method.strategies.items()})


# The same sequences in every run, whatever profile is loaded: the seed comes from the test's code
# (derandomize), nothing is replayed from an earlier run (database=None).
FUZZ_SETTINGS = settings(
    parent=settings.get_profile("default"), max_examples=SEQUENCES, stateful_step_count=STEPS,
    derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck),
    print_blob=True)


@pytest.fixture
def without_local_constants(monkeypatch):
    """Hypothesis (6.131.1 on) now and then draws, instead of a random value, a literal from the
    source of any project module loaded in the process, so the sequences would change with the
    modules that earlier tests imported. It has no setting for that: the fuzz gives it no such
    literals (its own fixed list of edge values stays). The name is Hypothesis' internal one, for
    the version the lock pins; tests/fmu/test_fmu_fuzz_determinism.py checks the effect."""
    monkeypatch.setattr(providers, "_get_local_constants", Constants)
    providers.CONSTANTS_CACHE.cache.clear()   # (the constants allowed per draw, with the old set)
    yield
    providers.CONSTANTS_CACHE.cache.clear()
