"""``hydrocyl cross-check``: the shipped FMUs with reference results, laid out as an exporting
tool's part of the Modelica Association's FMI cross-check repository (its rules 9.1.4 and 9.1.5,
docs/install.md):

    fmus/<FMI version>/<cs|me>/<platform>/hydrocyl/<hydrocyl version>/<model>/
        <model>.fmu       the FMU as shipped (binaries for every platform, sources/)
        <model>_in.csv    the inputs of the experiment (models/cross_check.toml)
        <model>_ref.csv   the outputs the FMU computes under them, through fmpy
        <model>_ref.opt   start, stop, step and tolerance of that simulation
        ReadMe.md         what the FMU is and how the reference was made

for every FMI version and both interfaces the FMU provides, and every platform it has a binary
for (linux64 and win64; FMI 3.0's x86_64-linux and x86_64-windows keep the cross-check's names).
The communication step (StepSize) and tolerance (RelTol) are the FMU's DefaultExperiment, which
is what an importer such as fmpy's cross-check runner uses without them; model exchange is
integrated with fmpy's CVode (StepSize 0: a variable-step solver). The CSV files follow the
rules' Appendix B: a quoted header of the variables' names, time first, numbers in C notation.
"""
from __future__ import annotations

import math
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

import fmpy
import numpy as np
from fmpy.cross_check.validate_vendor_repo import validate_test_fmu
from tqdm import tqdm

from hydrocyl import __version__
from hydrocyl.cosim.scenario import read_toml
from hydrocyl.errors import UserError
from hydrocyl.fmu.release import FMI2_PLATFORMS, binaries, shipped_fmus
from hydrocyl.models import parameters

TOOL = "hydrocyl"
EXPERIMENTS = Path(parameters.__file__).with_name("cross_check.toml")
INTERFACES = {"cs": "CoSimulation", "me": "ModelExchange"}


@dataclass(frozen=True)
class Sine:
    """offset + amplitude * sin(2 pi frequency t), in the input's unit (frequency in Hz)."""

    offset: float
    amplitude: float
    frequency: float

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return self.offset + self.amplitude * np.sin(2 * math.pi * self.frequency * t)


@dataclass(frozen=True)
class Experiment:
    """A model's cross-check experiment (models/cross_check.toml)."""

    model: str
    description: str
    stop_time: float
    inputs: dict[str, Sine]


def load_experiment(model: str) -> Experiment:
    table = read_toml(EXPERIMENTS, UserError)
    if model not in table:
        raise UserError(f"{EXPERIMENTS}: no experiment for the model {model!r}")
    entry = table[model]
    try:
        experiment = Experiment(model, entry["description"], float(entry["stop_time"]),
                                {name: Sine(**sine) for name, sine in entry["inputs"].items()})
    except (KeyError, TypeError, ValueError) as problem:
        raise UserError(f"{EXPERIMENTS} [{model}]: needs description, stop_time and inputs "
                        f"of offset, amplitude and frequency ({problem})") from None
    if not experiment.stop_time > 0:
        raise UserError(f"{EXPERIMENTS} [{model}]: stop_time {experiment.stop_time}: must be "
                        "positive")
    return experiment


@dataclass(frozen=True)
class Settings:
    """What ``<model>_ref.opt`` says, the interface's share of the FMU's DefaultExperiment."""

    start_time: float
    stop_time: float
    step_size: float          # communication step (cs); 0 for a variable-step solver (me)
    tolerance: float
    output_interval: float

    def text(self) -> str:
        rows = [("StartTime", self.start_time), ("StopTime", self.stop_time),
                ("StepSize", self.step_size), ("RelTol", self.tolerance)]
        if self.step_size == 0:
            rows.append(("OutputIntervalLength", self.output_interval))
        return "".join(f"{name}, {value!r}\n" for name, value in rows)


def settings(description, experiment: Experiment, interface: str) -> Settings:
    default = description.defaultExperiment
    if default is None or default.stepSize is None or default.tolerance is None:
        raise UserError(f"{experiment.model}: the model description has no DefaultExperiment "
                        "with stepSize and tolerance")
    step = float(default.stepSize)
    return Settings(0.0, experiment.stop_time, step if interface == "cs" else 0.0,
                    float(default.tolerance), step)


def input_signals(description, experiment: Experiment, step: float) -> np.ndarray:
    """The inputs at every communication point from 0 to the stop time, as fmpy takes them."""
    inputs = [v.name for v in description.modelVariables if v.causality == "input"]
    if set(inputs) != set(experiment.inputs):
        raise UserError(f"{EXPERIMENTS} [{experiment.model}]: inputs "
                        f"{', '.join(sorted(experiment.inputs))} given, the FMU's are "
                        f"{', '.join(sorted(inputs))}")
    time = step * np.arange(round(experiment.stop_time / step) + 1)
    signals = np.zeros(len(time), dtype=[("time", float)] + [(name, float) for name in inputs])
    signals["time"] = time
    for name in inputs:
        signals[name] = experiment.inputs[name](time)
    return signals


def reference(fmu: Path, description, interface: str, options: Settings,
              inputs: np.ndarray) -> np.ndarray:
    """Every output of the FMU through the experiment, as fmpy computes it."""
    outputs = [v.name for v in description.modelVariables if v.causality == "output"]
    return fmpy.simulate_fmu(
        str(fmu), fmi_type=INTERFACES[interface], start_time=options.start_time,
        stop_time=options.stop_time, relative_tolerance=options.tolerance,
        output_interval=options.output_interval, input=inputs, output=outputs)


def write_csv(table: np.ndarray, path: Path) -> None:
    """The cross-check's CSV: quoted names, then rows of %.17g (exact for a float64)."""
    with open(path, "w", newline="") as f:
        f.write(",".join(f'"{name}"' for name in table.dtype.names) + "\n")
        for row in table:
            f.write(",".join("%.17g" % value for value in row) + "\n")


def readme(description, experiment: Experiment, interface: str, platform: str,
           options: Settings) -> str:
    """ReadMe.md of a folder."""
    model, version = experiment.model, description.fmiVersion
    units = {v.name: v.unit or (v.declaredType.unit if v.declaredType else None)
             for v in description.modelVariables}
    inputs = []
    for name, s in experiment.inputs.items():
        sine = f"{s.offset:g} + {s.amplitude:g} sin(2π · {s.frequency:g} Hz · t)"
        unit = units.get(name)
        inputs.append(f"{name} = ({sine}) {unit}" if unit not in (None, "1") else f"{name} = {sine}")
    inputs = ", ".join(inputs)
    if interface == "cs":
        kind = "co-simulation"
        solver = (f"co-simulation with the FMU's embedded solver, communication step "
                  f"{options.step_size:g} s, tolerance {options.tolerance:g} passed to the FMU")
    else:
        kind = "model exchange"
        solver = (f"model exchange integrated by fmpy's CVode at relative tolerance "
                  f"{options.tolerance:g}, outputs every {options.output_interval:g} s")
    return f"""# {model}: FMI {version}, {kind}, {platform}

{description.description.rstrip(".")}.

Exported by {TOOL} {__version__} (`hydrocyl build-fmu`); this folder was written by
`hydrocyl cross-check`. The FMU holds its binaries for every platform it runs on and its C
sources (`sources/`); it needs no licence and no other file.

## Experiment

{experiment.description[0].upper() + experiment.description[1:]}: {inputs}, from
{options.start_time:g} s to {options.stop_time:g} s, given at every {options.output_interval:g} s
in `{model}_in.csv` (linear in between); every parameter at its default.

## Reference

`{model}_ref.csv` holds every output of the FMU, computed by fmpy {fmpy.__version__}
(`fmpy.simulate_fmu`) on {fmpy.platform} with the FMU's {fmpy.platform} binary: {solver}
(`{model}_ref.opt`). The folders of the other platforms hold the same FMU and reference.

## License

BSD-2-Clause, as all of {TOOL}.
"""


def interfaces(description) -> list[str]:
    """The cross-check's FMI types the FMU provides (cs, me)."""
    return [interface for interface, element in (("cs", description.coSimulation),
                                                 ("me", description.modelExchange))
            if element is not None]


def write_folders(out: Path, fmu: Path, description, progress) -> list[Path]:
    """Every cross-check folder of one FMU under ``out``; returns them."""
    model = (description.coSimulation or description.modelExchange).modelIdentifier
    experiment = load_experiment(model)
    platforms = sorted({FMI2_PLATFORMS[p] for p in binaries(fmu)})  # the cross-check's names
    folders = []
    for interface in interfaces(description):
        options = settings(description, experiment, interface)
        inputs = input_signals(description, experiment, options.output_interval)
        progress.set_postfix_str(f"{model} FMI {description.fmiVersion} {interface}")
        result = reference(fmu, description, interface, options, inputs)
        progress.update(1)
        for platform in platforms:
            folder = (out / "fmus" / description.fmiVersion / interface / platform / TOOL
                      / __version__ / model)
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(fmu, folder / f"{model}.fmu")
            write_csv(inputs, folder / f"{model}_in.csv")
            write_csv(result, folder / f"{model}_ref.csv")
            (folder / f"{model}_ref.opt").write_text(options.text())
            (folder / "ReadMe.md").write_text(readme(description, experiment, interface,
                                                     platform, options))
            folders.append(folder)
    return folders


def cross_check(out: Path) -> dict[Path, list[str]]:
    """Write the cross-check folders of every shipped FMU that has an experiment in
    models/cross_check.toml (the plant's; the sampled-data controller and scenario FMUs have
    none) under ``out``; returns each folder with the problems fmpy's check of a vendor
    repository (``validate_test_fmu``) finds in it."""
    experiments = read_toml(EXPERIMENTS, UserError)
    shipped = [(fmu, fmpy.read_model_description(str(fmu))) for _, fmu in shipped_fmus()
               if fmu.stem in experiments]
    folders = []
    with tqdm(total=sum(len(interfaces(d)) for _, d in shipped), desc="cross-check",
              unit="simulation", disable=None, file=sys.stderr) as progress:
        for fmu, description in shipped:
            folders += write_folders(out, fmu, description, progress)
    return {folder: validate_test_fmu(str(folder)) for folder in folders}
