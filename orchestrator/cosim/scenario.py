"""Scenario files (TOML): one closed-loop study, validated before anything runs.

A scenario gives the plant's parameter overrides, the rough model's parameters (its mismatch
against the plant), the nominal trajectory, the disturbance F_d(t), the controller settings and
mode, the seeded sensor noise, the duration, the mapping of the plant's variables to the FMU's
names, and the figure layout. ``models/scenarios/`` ships the paper's three studies. Any error
names the file and the key.

A file may start from another, ``base = "fig2"`` (a shipped scenario's name, or a .toml path
relative to the file's folder): its keys are merged over the base's, table by table and key by
key (``merge_tables``); a chain of bases must not lead back to one of its files. Overrides by
dotted key (``load_scenario(..., overrides=)``, ``hydrocyl run --set``) set their key last.
Every value then gets the same checks, from a file, its base or an override.
docs/scenarios.md is the reference of the format.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydrocyl.models import parameters, ranges
from hydrocyl.models.sensors import data_sheet_noise
from hydrocyl.errors import UserError
from hydrocyl.control.controller import ControllerSettings
from hydrocyl.control.disturbance import Disturbance
from hydrocyl.control.rough_model import ROUGH_MODEL_PARAMETERS
from hydrocyl.control.trajectory import TRAJECTORY_KINDS, trajectory_from_settings

SCENARIO_DIR = Path(parameters.__file__).with_name("scenarios")
# The keys of a scenario file's top level (tables and values), and those it must have once its
# base is merged in; BASE_KEY names the file it starts from.
SCENARIO_KEYS = ("description", "duration", "plant", "rough_model", "trajectory", "disturbance",
                 "controller", "noise", "variables", "figure")
REQUIRED_KEYS = ("duration", "trajectory", "controller")
BASE_KEY = "base"
MAX_TOML_DEPTH = 8
"""The deepest nesting of tables and arrays a scenario or sweep file may have (the shipped ones
reach 3: a table of arrays of arrays); deeper is refused before anything walks the document."""
FIGURE_ROWS = ("tracking", "tracking_error", "phase", "phase_zoom", "p_A", "p_B", "friction",
               "S_minus_I_norm", "U", "beta")


class ScenarioError(UserError):
    """A scenario file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class SensorNoise:
    """Seeded white measurement noise on every sensor the controllers read (docs/sensors.md):
    standard deviations per sample in SI units (0 = none), pressure_std for each chamber's
    transmitter (p_A and p_B, two channels), force_std for the load cell measuring F_d;
    position_resolution (m, 0 = none) quantises the noisy position as an encoder does. seed in
    [0, 2**63 - 1] (hydrocyl.models.ranges) seeds the generator of hydrocyl.control.noise."""

    position_std: float = 0.0
    velocity_std: float = 0.0
    acceleration_std: float = 0.0
    pressure_std: float = 0.0
    force_std: float = 0.0
    position_resolution: float = 0.0
    seed: int = 0


NOISE_LEVELS = tuple(f.name for f in dataclasses.fields(SensorNoise) if f.name != "seed")
NOISE_CASES = ("none", "accelerometer", "all_sensors")
"""The named noise cases (with_noise_case): no noise; the scenario's own [noise] table (the
shipped scenarios': the paper's reading, an accelerometer with 0.02 m/s^2 rms); the data-sheet
levels of models/sensors.toml on every sensor, with the scenario's seed."""


@dataclass(frozen=True)
class FigureLayout:
    """Rows of the scenario's figure (see FIGURE_ROWS); zoom_last (s) is the window of the
    zoomed phase excerpt at the end of the run."""

    title: str = ""
    rows: tuple[str, ...] = ("tracking", "phase", "p_A", "p_B", "friction")
    zoom_last: float = 0.5


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str
    description: str
    duration: float
    plant: dict[str, float]
    rough_model: dict[str, float]
    trajectory_settings: dict[str, Any]
    disturbance: Disturbance
    controller: ControllerSettings
    noise: SensorNoise
    variables: dict[str, str] = field(default_factory=dict)
    figure: FigureLayout = FigureLayout()
    noise_case: str = "accelerometer"  # which of NOISE_CASES a noisy run applies (sensor_noise)
    # the dotted-key overrides load_scenario applied (hydrocyl run --set), as given
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def trajectory(self):
        return trajectory_from_settings(**self.trajectory_settings)

    def with_mode(self, mode: str) -> "Scenario":
        return dataclasses.replace(self, controller=dataclasses.replace(self.controller, mode=mode))

    def with_noise_case(self, case: str) -> "Scenario":
        """The scenario whose runs with noise (simulate(..., noisy=True)) apply the sensor noise
        of a case of NOISE_CASES (see sensor_noise); in the case "none" such a run is the
        noise-free run."""
        if case not in NOISE_CASES:
            raise ValueError(f"noise case {case!r} must be one of {', '.join(NOISE_CASES)}")
        return dataclasses.replace(self, noise_case=case)

    @property
    def sensor_noise(self) -> SensorNoise:
        """The noise a noisy run applies, by ``noise_case``: "accelerometer" the scenario file's
        [noise] table (``noise``), "all_sensors" the data-sheet levels of models/sensors.toml,
        "none" every level 0; the seed is the scenario's in each."""
        if self.noise_case == "accelerometer":
            return self.noise
        levels = data_sheet_noise() if self.noise_case == "all_sensors" else dict.fromkeys(NOISE_LEVELS, 0.0)
        return SensorNoise(**levels, seed=self.noise.seed)

    def plant_parameters(self) -> dict[str, float]:
        """Every plant parameter for this run (SI): plant.toml defaults, the scenario's overrides,
        and the initial state made consistent with the nominal trajectory and a static start:
        y_start = y_N(0), v_start = 0, z_start = 0, and p_A_start from p_B_start so that the net
        force of eq. 6 vanishes with the disturbance at t = 0 (friction is zero at rest with z = 0)."""
        values = parameters.default_parameters() | self.plant
        values["y_start"] = float(self.trajectory.evaluate(0.0)[0])
        if "p_A_start" not in self.plant:
            values["p_A_start"] = (values["p_B_start"] / values["phi"]
                                   + float(self.disturbance.force(0.0)) / values["A_A"])
        return values

    def plant_overrides(self) -> dict[str, float]:
        """The parameters the master loop sets in the FMU: those differing from plant.toml's
        defaults (set explicitly, so an FMU with other defaults still gets ours), plus the
        initial state."""
        defaults = parameters.default_parameters()
        values = self.plant_parameters()
        keep = set(self.plant) | {"y_start", "v_start", "p_A_start", "p_B_start", "z_start"}
        return {k: v for k, v in values.items() if k in keep or v != defaults[k]}

    def rough_model_parameters(self) -> dict[str, float]:
        """The rough model's own copy of the plant's parameters: the plant's values for this
        run, with the scenario's deliberate mismatch on top."""
        values = self.plant_parameters()
        return {k: values[k] for k in ROUGH_MODEL_PARAMETERS} | self.rough_model


def shipped_or_given(name_or_path: str | Path, folder: Path, kind: str, error: type) -> Path:
    """A path as given (a .toml name or an existing file), or the name of a file shipped in
    ``folder`` (``fig1`` -> folder/fig1.toml); else ``error`` listing the shipped ones."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.is_file():
        return path
    shipped = folder / f"{name_or_path}.toml"
    if shipped.exists():
        return shipped
    names = ", ".join(sorted(p.stem for p in folder.glob("*.toml")))
    raise error(f"no {kind} file {name_or_path!r} (shipped {kind}s: {names})")


def read_toml(path: Path, error: type) -> dict:
    """The parsed TOML file, or ``error`` saying why it cannot be read: also for a document
    nested deeper than MAX_TOML_DEPTH, and for a file name that would break a line of the
    run's files (a newline or another control character)."""
    if not path.name.isprintable():
        raise error(f"{path.name!r}: the file's name has a control character (a newline?), which "
                    "would break the lines of the run's files; rename it")
    try:
        with open(path, "rb") as f:
            document = tomllib.load(f)
    except RecursionError:
        raise error(f"{path}: nested too deep (at most {MAX_TOML_DEPTH} levels of tables and "
                    "arrays)") from None
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a TOML file") from None
    except OSError as problem:
        raise error(f"{path}: cannot be read: {problem.strerror}") from None
    except tomllib.TOMLDecodeError as problem:
        raise error(f"{path}: not valid TOML: {problem}") from None
    except UnicodeDecodeError as problem:
        raise error(f"{path}: not UTF-8 text (TOML files are UTF-8): byte {problem.object[problem.start]:#04x} "
                    f"at offset {problem.start}") from None
    where = too_deep(document)
    if where:
        raise error(f"{path}: {where}: nested too deep (at most {MAX_TOML_DEPTH} levels of tables "
                    "and arrays)")
    return document


def too_deep(document: dict) -> str:
    """The dotted key (shortened) of the first value nested deeper than MAX_TOML_DEPTH, or "".
    Walked without recursion, so any depth is safe to look at."""
    pending = [(document, (), 1)]
    while pending:
        value, keys, depth = pending.pop()
        if depth > MAX_TOML_DEPTH:
            return ranges.short(".".join(keys), 60).strip("'")
        children = value.items() if isinstance(value, dict) else enumerate(value)
        for key, child in children:
            if isinstance(child, (dict, list)):
                pending.append((child, keys + (str(key),), depth + 1))
    return ""


def scenario_path(name_or_path: str | Path) -> Path:
    """A path as given, or the name of a shipped scenario (``fig1`` -> models/scenarios/fig1.toml)."""
    return shipped_or_given(name_or_path, SCENARIO_DIR, "scenario", ScenarioError)


def load_scenario(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file (its base merged in); ``overrides`` maps dotted keys
    (``"rough_model.m"``, ``"controller.gamma"``) to values set before validation (sweeps and
    ``hydrocyl run --set`` use this). The scenario keeps them in ``overrides``."""
    path = scenario_path(name_or_path)
    raw = apply_overrides(read_scenario_file(path), overrides or {}, path)
    scenario = parse_scenario(raw, name=path.stem, source=str(path))
    return dataclasses.replace(scenario, overrides=dict(overrides or {}))


def read_scenario_file(path: Path) -> dict:
    """The file's TOML with its base (and the base's base ...) merged under it, not yet
    validated; a ScenarioError for a base that is not a string, cannot be found or read, or
    leads back to a file of the chain."""
    path = Path(path)
    return _with_bases(path, read_toml(path, ScenarioError), (path.resolve(),))


def _with_bases(path: Path, raw: dict, chain: tuple[Path, ...]) -> dict:
    if BASE_KEY not in raw:
        return raw
    base = raw.pop(BASE_KEY)
    if not isinstance(base, str):
        raise ScenarioError(f"{path}: {BASE_KEY}: must be a string (a shipped scenario's name "
                            f"or a .toml file), not {type(base).__name__}")
    try:
        base_path = path.parent / base if base.endswith(".toml") else scenario_path(base)
        if base_path.resolve() in chain:
            files = " -> ".join(p.name for p in (*chain, base_path.resolve()))
            raise ScenarioError(f"leads back to a file of the chain ({files}): bases must not "
                                "form a cycle")
        base_raw = read_toml(base_path, ScenarioError)
    except ScenarioError as error:
        raise ScenarioError(f"{path}: {BASE_KEY}: {error}") from None
    return merge_tables(_with_bases(base_path, base_raw, (*chain, base_path.resolve())), raw)


def merge_tables(base: dict, top: dict) -> dict:
    """``top`` over ``base``: a key of ``top`` replaces the base's value, except that a table
    given in both is merged key by key, the same way, unless its ``kind`` changes (a trajectory
    of another kind has other keys): then ``top``'s table replaces the base's. Arrays are
    values: they replace, not append. Neither argument is changed."""
    merged = copy.deepcopy(base)
    for key, value in top.items():
        old = merged.get(key)
        if (isinstance(old, dict) and isinstance(value, dict)
                and value.get("kind", old.get("kind")) == old.get("kind")):
            merged[key] = merge_tables(old, value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


_BARE_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")


def parse_setting(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``hydrocyl run --set``: a dotted key and a TOML value (``plant.m=70``,
    ``controller.poles=[-20, -25, -30]``, ``controller.mode="fixed"``); a bare word that is no
    TOML value is taken as a string (``controller.mode=fixed``). A ScenarioError when malformed;
    the value's checks are the scenario's."""
    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    shown = ranges.short(text)
    if not sep or not all(_BARE_WORD.fullmatch(part) for part in key.split(".")):
        raise ScenarioError(f"--set {shown}: expected KEY=VALUE with a dotted KEY, e.g. plant.m=70")
    try:
        parsed = tomllib.loads(f"value = {value}")["value"]
    except RecursionError:
        parsed = None
    except tomllib.TOMLDecodeError:
        if _BARE_WORD.fullmatch(value):
            return key, value
        raise ScenarioError(f"--set {shown}: {ranges.short(value)} is not a TOML value (a number, "
                            "true or false, \"text\" in quotes, an array [...] or an inline "
                            "table {...})") from None
    if parsed is None or too_deep({key: parsed}):
        raise ScenarioError(f"--set {shown}: nested too deep (at most {MAX_TOML_DEPTH} levels of "
                            "tables and arrays)")
    return key, parsed


def apply_overrides(raw: dict, overrides: dict[str, Any], path) -> dict:
    """``raw`` with each dotted key of ``overrides`` set to its value (a table value replaces
    the table)."""
    raw = copy.deepcopy(raw)
    for dotted, value in overrides.items():
        *sections, key = dotted.split(".")
        table = raw
        for section in sections:
            table = table.setdefault(section, {})
            if not isinstance(table, dict):
                raise ScenarioError(f"{path}: override {dotted!r}: {section!r} is not a table")
        table[key] = value
    return raw


def parse_scenario(raw: dict, name: str, source: str, physics: bool = True) -> Scenario:
    """The validated scenario; with ``physics``, also refused when the plant cannot do it (see
    physics_problem; sweeps check that per run instead, recording such a run as failed)."""
    checker = TomlChecker(source)
    checker.keys(raw, "", set(SCENARIO_KEYS), required=set(REQUIRED_KEYS))
    description = checker.string(raw, "description", default="")
    duration = checker.number(raw, "duration")

    plant = checker.plant_table(raw)
    rough = checker.numbers_table(raw, "rough_model", dict.fromkeys(ROUGH_MODEL_PARAMETERS))
    try:
        parameters.check_parameters(rough)
    except ValueError as error:
        checker.fail("rough_model", str(error).replace("plant parameter", "rough model parameter"))
    for key in ("y_start", "v_start", "z_start"):
        if key in plant:
            checker.fail(f"plant.{key}", "is set from the nominal trajectory's start (a static start at y_N(0)); remove it")
    try:
        parameters.check_parameters(plant)
    except ValueError as error:
        checker.fail("plant", str(error))

    trajectory = checker.table(raw, "trajectory")
    shape = TRAJECTORY_KINDS.get(trajectory.get("kind")) if isinstance(trajectory.get("kind"), str) else None
    for field_name in (f.name for f in dataclasses.fields(shape)) if shape else ():
        if field_name in trajectory:
            checker.number(trajectory, field_name, prefix="trajectory.")
    try:
        trajectory_from_settings(**trajectory)
    except (TypeError, ValueError) as error:
        checker.fail("trajectory", str(error))

    disturbance_table = checker.numbers_table(raw, "disturbance", {f.name: 0.0 for f in dataclasses.fields(Disturbance)})
    try:
        disturbance = Disturbance(**disturbance_table)
    except ValueError as error:
        checker.fail("disturbance", str(error))

    controller = checker.dataclass_table(raw, "controller", ControllerSettings)
    if round(duration / controller.delta) < 1:
        checker.fail("duration", f"{duration:g} s is shorter than one control period "
                     f"(controller.delta = {controller.delta:g} s): the run would have no step")
    noise = checker.dataclass_table(raw, "noise", SensorNoise)

    variables = checker.table(raw, "variables")
    known_variables = {v.name for v in parameters.plant_variables()}
    for key, value in variables.items():
        if key not in known_variables:
            checker.fail(f"variables.{key}", f"unknown plant variable (known: {', '.join(sorted(known_variables))})")
        if not isinstance(value, str):
            checker.fail(f"variables.{key}", "must be a string (the FMU's variable name)")

    figure = checker.dataclass_table(raw, "figure", FigureLayout)
    for row in figure.rows:
        if row not in FIGURE_ROWS:
            checker.fail("figure.rows", f"unknown row {row!r} (known: {', '.join(FIGURE_ROWS)})")

    scenario = Scenario(name=name, source=source, description=description, duration=duration,
                        plant=plant, rough_model=rough, trajectory_settings=trajectory,
                        disturbance=disturbance, controller=controller, noise=noise,
                        variables=variables, figure=figure)
    key, reason = physics_problem(scenario) if physics else ("", "")
    if key:
        checker.fail(key, reason)
    return scenario


def physics_problem(scenario: Scenario) -> tuple[str, str]:
    """(key, reason) when the plant cannot do the study, from its parameters (models/plant.toml
    and the scenario's [plant]), else ("", ""): a nominal trajectory outside the stroke [0, H],
    or a disturbance larger than the force the pump pressure can hold (eq. 6 at rest:
    (p_A - p_B / phi) A_A = F_d with p_r <= p_A, p_B <= p_0, at most (p_0 - p_r / phi) A_A
    against positive F_d and (p_0 / phi - p_r) A_A against negative)."""
    values = parameters.default_parameters() | scenario.plant
    low, high = scenario.trajectory.position_range()
    H = values["H"]
    if low < 0 or high > H:
        return "trajectory", (f"the nominal position spans [{low:g}, {high:g}] m, outside the "
                              f"cylinder's stroke [0, {H:g}] m (plant.H)")
    d = scenario.disturbance
    if d.frequency > 0:
        lowest, highest = d.constant - abs(d.amplitude), d.constant + abs(d.amplitude)
    else:  # a constant force
        lowest = highest = d.constant + d.amplitude * math.sin(d.phase)
    A_A, phi, p_0, p_r = values["A_A"], values["phi"], values["p_0"], values["p_r"]
    push, pull = (p_0 - p_r / phi) * A_A, (p_0 / phi - p_r) * A_A
    pressures = (f"(plant.p_0 = {p_0 / 1e5:g} bar, plant.p_r = {p_r / 1e5:g} bar, "
                 f"plant.A_A = {A_A:g} m2, plant.phi = {phi:g})")
    if highest > push:
        return "disturbance", (f"F_d reaches {highest:.4g} N, more than the {push:.4g} N the pump "
                               f"pressure can hold, (p_0 - p_r/phi) A_A {pressures}")
    if -lowest > pull:
        return "disturbance", (f"F_d reaches {lowest:.4g} N, more than the {pull:.4g} N the pump "
                               f"pressure can hold the other way, (p_0/phi - p_r) A_A {pressures}")
    return "", ""


class TomlChecker:
    """Type checks of a parsed TOML document, with errors (of class ``error``) naming the file
    and the key; sweep files use it too."""

    error = ScenarioError

    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, problem: str):
        # a key or a value as long as the file, quoted in full, would hide the message
        if len(key) > 80:
            key = f"{key[:60]}... ({len(key)} characters)"
        if len(problem) > 400:
            problem = f"{problem[:300]}... ({len(problem)} characters)"
        raise self.error(f"{self.source}: {key}: {problem}")

    def keys(self, table: dict, prefix: str, allowed: set[str], required: set[str] = frozenset()):
        for key in table:
            if key not in allowed:
                self.fail(prefix + key, f"unknown key (allowed: {', '.join(sorted(allowed))})")
        for key in sorted(required - set(table)):
            self.fail(prefix + key, "missing")

    def string(self, table: dict, key: str, default: str) -> str:
        value = table.get(key, default)
        if not isinstance(value, str):
            self.fail(key, f"must be a string, not {type(value).__name__}")
        return value

    def number(self, table: dict, key: str, prefix: str = "") -> float:
        """A number within the range of ``prefix + key`` (hydrocyl.models.ranges)."""
        value = table[key]
        self.in_range(prefix + key, value)
        return float(value)

    def in_range(self, key: str, value, range_key: str | None = None) -> None:
        problem = ranges.problem(range_key or key, value)
        if problem:
            self.fail(key, problem)

    def table(self, raw: dict, key: str) -> dict:
        value = raw.get(key, {})
        if not isinstance(value, dict):
            self.fail(key, f"must be a table, not {type(value).__name__}")
        return dict(value)

    def plant_table(self, raw: dict) -> dict[str, float]:
        """The [plant] table: a Real parameter a number within its range, a discrete one
        (friction_model, solver: an Enumeration) one of its values or item names, held as the
        value (``"Karnopp"`` -> 2)."""
        table = self.table(raw, "plant")
        self.keys(table, "plant.", set(parameters.default_parameters()))
        values = {}
        for key, value in table.items():
            if parameters.PLANT.parameter(key).discrete:
                try:
                    values[key] = parameters.parameter_value(key, value)
                except ValueError as error:
                    self.fail(f"plant.{key}", str(error).replace(f"plant parameter {key} ", ""))
            else:
                values[key] = self.number(table, key, prefix="plant.")
        return values

    def numbers_table(self, raw: dict, key: str, allowed: dict) -> dict[str, float]:
        table = self.table(raw, key)
        self.keys(table, f"{key}.", set(allowed))
        return {k: self.number(table, k, prefix=f"{key}.") for k in table}

    def dataclass_table(self, raw: dict, key: str, cls):
        """A table whose keys are the fields of ``cls``, typed like each field's default."""
        table = self.table(raw, key)
        fields = {f.name: f for f in dataclasses.fields(cls)}
        self.keys(table, f"{key}.", set(fields))
        values = {}
        for name, value in table.items():
            default = fields[name].default
            values[name] = self._like(value, default, f"{key}.{name}", f"{key}.{name}")
        try:
            return cls(**values)
        except (TypeError, ValueError) as error:
            self.fail(key, str(error))

    def _like(self, value, default, key, range_key):
        """``value`` checked to be of the type of ``default``; a number also within the range of
        ``range_key`` (an array's items: the array's key)."""
        if isinstance(default, bool):
            if not isinstance(value, bool):
                self.fail(key, f"must be true or false, not {type(value).__name__}")
            return value
        if isinstance(default, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                self.fail(key, f"must be a number, not {type(value).__name__}")
            self.in_range(key, value, range_key)
            return float(value)
        if isinstance(default, int):
            if isinstance(value, bool) or not isinstance(value, int):
                self.fail(key, f"must be an integer, not {type(value).__name__}")
            self.in_range(key, value, range_key)
            return value
        if isinstance(default, str):
            if not isinstance(value, str):
                self.fail(key, f"must be a string, not {type(value).__name__}")
            return value
        if isinstance(default, tuple):
            if not isinstance(value, list):
                self.fail(key, f"must be an array, not {type(value).__name__}")
            item_default = default[0] if default else None
            return tuple(self._like(item, item_default, f"{key}[{i}]", range_key)
                         if item_default is not None else item for i, item in enumerate(value))
        return value
