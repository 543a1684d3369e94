"""The release FMUs: the set of FMUs the project ships, in the wheel's package data, in
``make dist``'s ``dist/``, through ``hydrocyl export-fmu`` and ``hydrocyl cross-check``.

``RELEASE_FMUS`` is the one list of them: each of ``MODELS`` in each FMI version of ``BUILDS``,
with the build that makes it. Everything that ships FMUs goes through it, and an installed wheel
lists what its package data holds, so a model added to ``MODELS`` is shipped everywhere. A
release FMU holds the build machine's binary, one per cross target (win64) and ``sources/``;
``release_problems`` says what one lacks.

The wheel is tagged by what its FMUs' binaries run on (docs/install.md): ``win_amd64`` for the
Windows DLL, ``manylinux_2_<N>_x86_64`` for the Linux shared library, N the newest glibc symbol
version the library asks for (read with objdump, which comes with gcc). Run as
``python -m hydrocyl.fmu.release FOLDER`` (setup.py does, while building the wheel), it builds
the release FMUs into FOLDER and prints that tag.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from hydrocyl.errors import UserError
from hydrocyl.fmu import build, fmi3
from hydrocyl.fmu.build import build_fmu
from hydrocyl.fmu.cross_compile import CROSS_TARGETS
from hydrocyl.fmu.fmi3 import build_fmu3
from hydrocyl.fmu.model import CONTROLLER_MODEL, PLANT_MODEL, SCENARIO_SIGNALS_MODEL, FmuModel
from hydrocyl.paths import CHECKOUT, PACKAGED_FMUS, built_fmu, packaged_fmu_path

# The FMI 2.0 name of each binaries/ folder, FMI 2.0's and FMI 3.0's.
FMI2_PLATFORMS = {build.PLATFORM: build.PLATFORM, fmi3.PLATFORM: build.PLATFORM,
                  **{t.platform: t.platform for t in CROSS_TARGETS},
                  **{fmi3.CROSS_PLATFORMS[t.platform]: t.platform for t in CROSS_TARGETS}}
# The wheel's platform tag of each binaries/ folder (None: the Linux tag, which depends on the
# library's glibc symbol versions).
WHEEL_PLATFORMS = {build.PLATFORM: None, fmi3.PLATFORM: None,
                   **{t.platform: "win_amd64" for t in CROSS_TARGETS},
                   **{fmi3.CROSS_PLATFORMS[t.platform]: "win_amd64" for t in CROSS_TARGETS}}
SUFFIXES = {build.PLATFORM: ".so", fmi3.PLATFORM: ".so",
            **{t.platform: t.suffix for t in CROSS_TARGETS},
            **{fmi3.CROSS_PLATFORMS[t.platform]: t.suffix for t in CROSS_TARGETS}}
# What a manylinux wheel's libraries may link against; the FMUs' need no more than these.
MANYLINUX_LIBRARIES = frozenset({"libc.so.6", "libm.so.6"})
# The glibc of the oldest manylinux tag (manylinux2014), for a library that names no version.
OLDEST_MANYLINUX_GLIBC = (2, 17)


@dataclass(frozen=True)
class ReleaseFmu:
    """One shipped FMU: the model in one FMI version."""

    fmu_model: FmuModel
    fmi_version: int
    builder: Callable[..., bool]   # builder(out, model=...) -> False when out was up to date
    platforms: tuple[str, ...]     # the binaries/ folders a release build holds

    @property
    def model(self) -> str:
        """The model's identifier: its modelIdentifier, the file's name."""
        return self.fmu_model.identifier

    def build(self, out: Path) -> bool:
        """Build it into ``out``; False when ``out`` was up to date."""
        return self.builder(out, model=self.fmu_model)

    @property
    def relative_path(self) -> Path:
        """Its place in the package data and in ``export-fmu``'s folder: ``2.0/<model>.fmu``."""
        return packaged_fmu_path(self.fmi_version, self.model).relative_to(PACKAGED_FMUS)


# The models that have an FMU (the plant, the adaptive controller and the scenario's signals the
# closed loop's SSP needs, docs/controller-fmu.md), and each FMI version's build with the
# binaries/ folders it makes (the build machine's, then one per cross target): every model is
# released in every version.
MODELS = (PLANT_MODEL, CONTROLLER_MODEL, SCENARIO_SIGNALS_MODEL)
BUILDS = {2: (build_fmu, (build.PLATFORM, *(t.platform for t in CROSS_TARGETS))),
          3: (build_fmu3, (fmi3.PLATFORM, *(fmi3.CROSS_PLATFORMS[t.platform]
                                            for t in CROSS_TARGETS)))}
RELEASE_FMUS = tuple(ReleaseFmu(model, version, *BUILDS[version])
                     for model in MODELS for version in BUILDS)


def shipped_fmus() -> list[tuple[Path, Path]]:
    """(place as ``2.0/<model>.fmu``, file) of every FMU this installation ships: from a
    checkout the release FMUs ``hydrocyl build-fmu`` built in ``build/`` (an error when one is
    not built), from a wheel its package data."""
    if not CHECKOUT:
        return [(path.relative_to(PACKAGED_FMUS), path)
                for path in sorted(PACKAGED_FMUS.glob("*/*.fmu"))]
    shipped = [(f.relative_path, built_fmu(f.fmi_version, f.model)) for f in RELEASE_FMUS]
    for _, fmu in shipped:
        if not fmu.is_file():
            raise UserError(f"no FMU at {fmu}: build it with 'hydrocyl build-fmu'")
    return shipped


def binaries(fmu: Path) -> dict[str, str]:
    """binaries/ folder -> the archive name of the model's library in it."""
    with zipfile.ZipFile(fmu) as archive:
        names = archive.namelist()
    found = {}
    for name in names:
        match = re.fullmatch(r"binaries/([^/]+)/([^/]+)", name)
        if match and match.group(1) in SUFFIXES and name.endswith(SUFFIXES[match.group(1)]):
            found[match.group(1)] = name
    return found


def release_problems(fmu: Path, release: ReleaseFmu) -> list[str]:
    """What keeps ``fmu`` from being the release build of ``release`` (empty: nothing)."""
    if not fmu.is_file():
        return [f"{fmu}: missing"]
    with zipfile.ZipFile(fmu) as archive:
        names = set(archive.namelist())
        description = archive.read("modelDescription.xml").decode()
    problems = [f"{fmu}: no binaries/{platform}/{release.model}{SUFFIXES[platform]}"
                for platform in release.platforms
                if f"binaries/{platform}/{release.model}{SUFFIXES[platform]}" not in names]
    if not any(name.startswith("sources/") and name.endswith(".c") for name in names):
        problems.append(f"{fmu}: no sources/")
    if f'fmiVersion="{release.fmi_version}.0"' not in description:
        problems.append(f"{fmu}: not an FMI {release.fmi_version}.0 FMU")
    return problems


def build_release(folder: Path) -> list[Path]:
    """Build every release FMU into ``folder`` (``2.0/<model>.fmu``, ...; each skipped when up
    to date) and remove any other FMU there; returns the FMUs."""
    written = []
    for release in RELEASE_FMUS:
        out = folder / release.relative_path
        release.build(out)
        written.append(out)
    for stale in set(folder.glob("*/*.fmu")) - set(written):
        stale.unlink()
    return written


def _glibc_version(library: Path) -> tuple[int, int]:
    """The newest glibc symbol version the ELF shared library needs (objdump -p); checks that
    it links nothing but MANYLINUX_LIBRARIES."""
    objdump = shutil.which("objdump")
    if objdump is None:
        raise UserError("objdump not found: it comes with gcc's binutils (apt-get install binutils)")
    result = subprocess.run([objdump, "-p", str(library)], capture_output=True, text=True)
    if result.returncode != 0:
        raise UserError(f"objdump -p {library} failed:\n{result.stderr}")
    foreign = set(re.findall(r"NEEDED\s+(\S+)", result.stdout)) - MANYLINUX_LIBRARIES
    if foreign:
        raise UserError(f"{library.name} links {', '.join(sorted(foreign))}: a manylinux wheel's "
                        f"libraries link only {', '.join(sorted(MANYLINUX_LIBRARIES))}")
    versions = [(int(a), int(b)) for a, b in re.findall(r"GLIBC_(\d+)\.(\d+)", result.stdout)]
    return max(versions, default=OLDEST_MANYLINUX_GLIBC)


def wheel_platform_tag(fmus: list[Path]) -> str:
    """The wheel's platform tag: the platforms on which every one of ``fmus`` has a binary, as a
    compressed tag set (``manylinux_2_29_x86_64.win_amd64``); the Linux tag's glibc version is
    the newest any of their Linux libraries needs."""
    common, glibc = None, OLDEST_MANYLINUX_GLIBC
    with tempfile.TemporaryDirectory() as tmp:
        for index, fmu in enumerate(fmus):
            tags = set()
            for platform, name in binaries(fmu).items():
                tag = WHEEL_PLATFORMS[platform]
                if tag is None:
                    with zipfile.ZipFile(fmu) as archive:
                        library = Path(archive.extract(name, Path(tmp) / str(index)))
                    glibc = max(glibc, _glibc_version(library))
                tags.add(tag)
            common = tags if common is None else common & tags
    if not common:
        raise UserError("the FMUs have no platform in common: no platform tag for the wheel")
    linux = f"manylinux_{glibc[0]}_{glibc[1]}_x86_64"
    return ".".join(sorted(linux if tag is None else tag for tag in common))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m hydrocyl.fmu.release",
        description="Build the release FMUs into FOLDER (FOLDER/2.0/<model>.fmu, ...) and print "
        "the wheel platform tag their binaries make (setup.py runs this).")
    parser.add_argument("folder", type=Path)
    parser.add_argument("--check", action="store_true",
                        help="only check that FOLDER holds every release FMU with all its "
                        "platforms' binaries and sources/; exit 1 when one does not")
    args = parser.parse_args(argv)
    try:
        if args.check:
            problems = [problem for release in RELEASE_FMUS
                        for problem in release_problems(args.folder / release.relative_path, release)]
            for problem in problems:
                print(problem, file=sys.stderr)
            return 1 if problems else 0
        print(wheel_platform_tag(build_release(args.folder)))
    except UserError as error:
        print(f"hydrocyl.fmu.release: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
