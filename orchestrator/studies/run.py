"""``hydrocyl run SCENARIO``: one closed-loop run, written as CSV (or an Arrow stream) and
metrics JSON.

Two ways: ``write_run`` writes a run held in memory (reproduce, which also plots it);
``stream_run`` (the command) streams the time series to the CSV (or, for long runs, the Arrow
stream of hydrocyl.studies.arrow_series) and folds it into the metrics as the loop runs, so its
memory does not grow with the duration. A streamed run's JSON is written before the first step
with status "running", the run's id and the time series' part file, and replaced (atomically)
by the final one at the end, when the part file is renamed to the series' name; the time
series' first line (schema) carries the same id and its end line (batch), written at the end,
the status, the row count and the data's checksum, which the JSON repeats. So a killed run is
recognisable (a JSON still "running", a part file without its end) and so are a time series
beside another run's JSON (the ids differ), rows deleted and data changed: see
``check_run_files``, which classifies whatever it finds and never raises. Every file is created
anew and renamed into place (hydrocyl.studies.output_files): a link in the output folder is
replaced, never written through.
"""
from __future__ import annotations

import dataclasses
import json
import os
import shutil
import uuid
from pathlib import Path
from typing import Callable

import numpy as np

from hydrocyl.cosim.master import ClosedLoop, RunResult, control_steps, run_columns
from hydrocyl.cosim.scenario import Scenario
from hydrocyl.errors import UserError
from hydrocyl.paths import shown_path
from hydrocyl.studies.arrow_series import ArrowRecorder, arrow_facts, read_arrow
from hydrocyl.studies.metrics import (MetricsAccumulator, compute_metrics, null_reasons,
                                      with_controller_counts)
from hydrocyl.studies.results import (CsvRecorder, SeriesFacts, csv_facts, read_csv, write_csv,
                                      write_json)


@dataclasses.dataclass(frozen=True)
class SeriesFormat:
    """A file format of the time series: its recorder, how a file tells its run id, status and
    rows, the most bytes a value takes (for the disk-space check before a run), and its reader
    (the series as arrays by signal name)."""

    recorder: type
    facts: Callable[[Path], SeriesFacts]
    bytes_per_value: int
    read: Callable[[Path], dict]


SERIES_FORMATS = {
    # %.17g of a negative float with an exponent, and the comma
    "csv": SeriesFormat(CsvRecorder, csv_facts, 25, read_csv),
    # float64, and the batches' headers
    "arrow": SeriesFormat(ArrowRecorder, arrow_facts, 9, read_arrow),
}
FINISHED = ("completed", "failed", "interrupted")


# The file names' mark of a noise case (hydrocyl.cosim.scenario.NOISE_CASES).
NOISE_SUFFIXES = {"none": "", "accelerometer": "_noisy", "all_sensors": "_all_sensors"}


def run_name(scenario: str, mode: str, noise: str) -> str:
    """The files' stem of a run of ``mode`` in the noise case ``noise``."""
    return f"{scenario}_{mode}{NOISE_SUFFIXES[noise]}"


def steps_planned(scenario: Scenario) -> int:
    return control_steps(scenario.duration, scenario.controller)


def summary(scenario: Scenario, result: RunResult, metrics: dict | None = None) -> dict:
    """The metrics JSON of a run: what ran, how it ended, and its metrics (computed from the
    run's arrays unless given); ``overrides`` only for a scenario loaded with some (``hydrocyl
    run --set``), ``controller_tuning`` only for a controller that tuned itself to the plant (the
    "pid" baseline's gains)."""
    U_max = scenario.plant_parameters()["U_max"]
    planned = steps_planned(scenario)
    tuned = {"controller_tuning": result.tuning} if result.tuning else {}
    overridden = {"overrides": scenario.overrides} if scenario.overrides else {}
    metrics = compute_metrics(result, U_max, planned) if metrics is None else metrics
    return {
        "scenario": scenario.name,
        "source": shown_path(scenario.source),
        **overridden,
        "mode": result.mode,
        "noisy": result.noisy,
        "noise": result.noise,
        "status": result.status,
        "message": result.message,
        "steps_done": result.steps,
        "steps_planned": planned,
        "controller": dataclasses.asdict(scenario.with_mode(result.mode).controller),
        **tuned,
        "metrics": metrics,
        # strict JSON writes a metric that is not finite as null: here is why, by its key
        "null_metrics": null_reasons(metrics, result.steps, planned // 2),
        "plant_messages": result.plant_messages,
    }


def output_folder(out: Path) -> Path:
    """``out``, created if need be; a UserError before any work when it cannot be."""
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"cannot create the output folder {out}: {error.strerror}") from None
    return out


def _new_run_id() -> str:
    return uuid.uuid4().hex[:16]


def write_run(scenario: Scenario, result: RunResult, out: Path) -> tuple[Path, Path, dict]:
    """The CSV and JSON of a run held in memory; returns them and the summary (without the
    files' run id, so that the summary of the same run is the same every time)."""
    output_folder(out)
    stem = run_name(scenario.name, result.mode, result.noise)
    csv_path, json_path = out / f"{stem}.csv", out / f"{stem}.json"
    run_id = _new_run_id()
    checksum = write_csv(result, csv_path, run_id)
    info = summary(scenario, result)
    write_json({"run_id": run_id} | info | {"series": csv_path.name, "series_rows": result.steps,
                                            "series_sha256": checksum}, json_path)
    return csv_path, json_path, info


@dataclasses.dataclass
class StreamedRun:
    """How ``stream_run`` went: the result (no arrays), the summary, the files, and
    ``problem``, a message when a file could not be finished (a full disk)."""

    result: RunResult
    info: dict
    series_path: Path
    json_path: Path
    problem: str = ""


def check_output_paths(out: Path, stem: str, steps: int, series_format: str = "csv",
                       overwrite: bool = False) -> tuple[Path, Path]:
    """The run's time-series and JSON paths in ``out``; a UserError, before any work, when one
    of them is a folder, the disk has not room for the time series, or the JSON is that of a
    run that did not end (killed or interrupted) and ``overwrite`` is not given."""
    output_folder(out)
    series_path, json_path = out / f"{stem}.{series_format}", out / f"{stem}.json"
    for path in (series_path, json_path):
        if path.is_dir():
            raise UserError(f"{path}: is a folder, where the run's file goes; remove it or choose another --out")
    unfinished = _unfinished_run(json_path)
    if unfinished and not overwrite:
        raise UserError(f"{json_path}: {unfinished}; --overwrite replaces its files, or choose "
                        "another --out")
    needed = steps * len(run_columns()) * SERIES_FORMATS[series_format].bytes_per_value
    free = shutil.disk_usage(out).free + (series_path.stat().st_size if series_path.exists() else 0)
    if needed > free:
        raise UserError(f"{series_path}: the run's {steps} steps need up to {needed / 1e9:.3g} GB of "
                        f"{series_format}, {out} has {free / 1e9:.3g} GB free; shorten duration or "
                        "choose another --out")
    return series_path, json_path


def _unfinished_run(json_path: Path) -> str:
    """Empty unless ``json_path`` holds a run that did not end or cannot be read: what it holds.
    A link there is no run's file (the run replaces it)."""
    if not os.path.lexists(json_path) or json_path.is_symlink():
        return ""
    info = _read_json(json_path)
    if isinstance(info, str):
        return f"holds a run's JSON that {info}"
    status = info.get("status")
    if status == "running":
        return "holds a run that did not end (killed?)"
    if status == "interrupted":
        return "holds an interrupted run"
    return ""


def _read_json(path: Path) -> dict | str:
    """The JSON object in ``path``, or why there is none (strict: NaN is not JSON)."""
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        return "is missing"
    except OSError as error:
        return f"cannot be read ({error.strerror or error})"
    try:
        value = json.loads(text, parse_constant=_refuse_constant)
    except (ValueError, RecursionError):
        return "is not valid JSON (cut short or damaged)"
    return value if isinstance(value, dict) else f"is not a JSON object but {type(value).__name__}"


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def _remove_part_file(out: Path, json_path: Path) -> None:
    """The part file an unfinished run's JSON names, if it is a plain name in ``out``."""
    info = _read_json(json_path)
    name = info.get("series") if isinstance(info, dict) else None
    if isinstance(name, str) and _plain_name(name) and ".part." in name:
        try:
            os.unlink(out / name)  # a link is removed itself, its target stays
        except OSError:
            pass


def _plain_name(name: str) -> bool:
    return name not in ("", ".", "..") and not any(c in name for c in "/\\\0") and name.isprintable()


def stream_run(scenario: Scenario, out: Path, *, mode: str | None = None, noisy: bool = False,
               fmu: str | Path, progress: bool = False, series_format: str = "csv",
               overwrite: bool = False, controller_fmu: str | Path | None = None) -> StreamedRun:
    """Run the scenario streaming its time series (``series_format``: "csv" or "arrow") and
    metrics into ``out`` (see the module's doc). Everything that can be checked is checked
    before the first step (UserError): the paths, the disk's room, a run there that did not end
    (replaced only with ``overwrite``), the FMU (it is instantiated first), the files' creation.
    ``controller_fmu``: the controller FMU in place of the Python controller (the adaptive
    modes; ClosedLoop), named in the JSON as ``controller_fmu``."""
    mode = mode or scenario.controller.mode
    noise = scenario.noise_case if noisy else "none"
    stem = run_name(scenario.name, mode, noise)
    planned = steps_planned(scenario)
    series_path, json_path = check_output_paths(out, stem, planned, series_format, overwrite)
    loop = ClosedLoop(scenario, mode=mode, noisy=noisy, fmu=fmu, controller_fmu=controller_fmu)
    stepped_by = {} if controller_fmu is None else {"controller_fmu": shown_path(controller_fmu)}
    run_id = _new_run_id()
    recorder = SERIES_FORMATS[series_format].recorder
    description = f"{scenario.name} {mode}" + ("" if noise == "none" else f" noise {noise}")
    series = recorder(series_path, run_id, description)
    started = {"run_id": run_id, "scenario": scenario.name, "source": shown_path(scenario.source),
               "mode": mode, "noisy": noisy, "noise": noise, **stepped_by, "status": "running",
               "steps_planned": planned, "series": series.writing_path.name}
    try:
        if overwrite:
            _remove_part_file(out, json_path)
        series.open()
        write_json(started, json_path)
    except OSError as error:
        loop.plant.close()
        series.close()
        if os.path.lexists(series.writing_path):
            os.unlink(series.writing_path)
        raise UserError(f"cannot write the run's files in {out}: {error.strerror or error}") from None
    metrics = MetricsAccumulator(scenario.plant_parameters()["U_max"], second_half_from=planned // 2)
    try:
        result = loop.run(progress, recorders=[series, metrics])
    except BaseException as error:
        series.close()
        if isinstance(error, Exception):  # a bug, not the user's: the JSON says so, not "running"
            write_json(started | {"status": "failed", "message": f"crashed: {type(error).__name__}: "
                                  f"{error}"}, json_path)
        raise
    problem = ""
    try:
        series.finish(result.status)
        written = series_path
    except OSError as error:
        problem = f"{series.writing_path}: its end could not be written ({error.strerror or error})"
        written = series.writing_path
    info = summary(scenario, result, with_controller_counts(metrics.metrics(), result)) | stepped_by
    try:
        write_json({"run_id": run_id} | info | {"series": written.name, "series_rows": series.rows,
                                                "series_sha256": series.digest.hexdigest()},
                   json_path)
    except OSError as error:
        problem = (problem + "; " if problem else "") + (f"{json_path}: the final JSON could not be "
                                                         f"written ({error.strerror or error}), it still says \"running\"")
    return StreamedRun(result, info, written, json_path, problem)


# What check_run_files demands of a run's JSON: key -> (types, what to say).
JSON_FIELDS = {"run_id": ((str,), "a string"), "status": ((str,), "a string"),
               "series": ((str,), "a file name")}
FINISHED_FIELDS = {"series_rows": ((int,), "an integer"), "series_sha256": ((str,), "a string")}


def check_run_files(json_path: str | Path) -> str:
    """Empty when a run's JSON and time series belong together, are complete and undamaged;
    else what is wrong, in one line. Never raises: whatever is on disk is classified (see
    docs/runs.md): the JSON missing, not JSON or lacking a field; its ``series`` naming a file
    outside the run's folder or a link; the time series missing, empty, cut inside its head,
    of another run, without its end (killed, cut short), with rows deleted or added, or with
    data that does not match its checksum; the run still "running" (killed)."""
    json_path = Path(json_path)
    try:
        return _check_run_files(json_path)
    except Exception as error:  # what the checks below did not foresee is damage all the same
        return f"{json_path}: cannot be checked ({type(error).__name__}: {error})"


def _check_run_files(json_path: Path) -> str:
    info = _read_json(json_path)
    if isinstance(info, str):
        return f"{json_path} {info}"
    fields = JSON_FIELDS | (FINISHED_FIELDS if info.get("status") != "running" else {})
    for key, (kinds, what) in fields.items():
        if key not in info:
            return f"{json_path}: has no {key!r}"
        if isinstance(info[key], bool) or not isinstance(info[key], kinds):
            return f"{json_path}: {key!r} must be {what}"
    status, run_id, name = info["status"], info["run_id"], info["series"]
    if status not in FINISHED + ("running",):
        return f"{json_path}: status {status[:40]!r} is none of a run's"
    if not _plain_name(name):
        return f"{json_path}: series {name[:60]!r} is not a file of the run's folder: refused"
    series_path = json_path.with_name(name)
    if series_path.is_symlink():
        return f"{series_path}: is a symbolic link, not the run's file: refused"
    if not series_path.exists():
        return f"{series_path}: missing"
    if not series_path.is_file():
        return f"{series_path}: not a file"
    series_format = SERIES_FORMATS.get(series_path.suffix[1:])
    if series_format is None:
        return f"{series_path}: neither .csv nor .arrow"
    facts = series_format.facts(series_path)
    if facts.damage and facts.run_id is None:
        return f"{series_path}: {facts.damage}" + (" (the JSON says \"running\": killed?)"
                                                   if status == "running" else "")
    if facts.run_id != run_id:
        return f"{series_path} is of run {facts.run_id}, {json_path} of run {run_id[:40]}: not the same run"
    if status == "running":
        return f"run {run_id} did not end (killed?): its JSON still says \"running\""
    if facts.damage:
        return f"{series_path}: {facts.damage}"
    if facts.status is None:
        return f"{series_path}: no end, cut short (the JSON says {status}: {str(info.get('message', ''))[:200]})"
    if facts.rows != info["series_rows"]:
        return f"{series_path}: its end says {facts.rows} rows, {json_path} says {info['series_rows']}"
    if facts.rows_found != facts.rows:
        return (f"{series_path}: has {facts.rows_found} data rows, its end says {facts.rows}: "
                "rows were deleted or added")
    if facts.sha256_found != facts.sha256:
        return f"{series_path}: its data does not match its checksum: damaged or edited"
    if facts.sha256 != info["series_sha256"]:
        return f"{series_path}: its checksum differs from the one in {json_path}"
    return ""


def read_run(json_path: str | Path) -> tuple[dict, dict[str, np.ndarray]]:
    """A run's JSON and its time series (the CSV or Arrow file the JSON names) as arrays by
    signal name, as far as written; a UserError when the JSON is no run's, or the series is
    missing, not a file of the run's folder, or another run's (check_run_files tells the rest:
    a run that did not end, a damaged series)."""
    json_path = Path(json_path)
    info = _read_json(json_path)
    if isinstance(info, str):
        raise UserError(f"{json_path}: {info.removeprefix('is ')}")
    if not all(isinstance(info.get(key), str) for key in ("run_id", "series", "mode", "scenario")):
        raise UserError(f"{json_path}: not the JSON of a run (hydrocyl run and reproduce write "
                        "one beside each time series)")
    series_path = json_path.with_name(info["series"])
    series_format = SERIES_FORMATS.get(series_path.suffix[1:])
    if not _plain_name(info["series"]) or series_path.is_symlink() or series_format is None:
        raise UserError(f"{json_path}: its series {info['series'][:60]!r} is not a time series "
                        "file of the run's folder")
    if not series_path.is_file():
        raise UserError(f"{series_path}: the run's time series is missing")
    series_id = series_format.facts(series_path).run_id
    if series_id != info["run_id"]:
        raise UserError(f"{series_path} is of run {series_id}, {json_path} of run "
                        f"{info['run_id'][:40]}: not the same run")
    return info, series_format.read(series_path)
