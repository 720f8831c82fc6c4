"""The version stamp of a built dualcrane FMU (stdlib only): what a master reads to refuse
FMUs built from different sources, without importing the build tooling."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path
from typing import Iterable
from xml.etree import ElementTree as ET

#: ``__version__ = "..."`` in a package's __init__.py, read without importing it
VERSION_RE = re.compile(r"""^__version__\s*=\s*['"]([^'"]+)['"]""", re.M)
#: resources/<VERSION_FILE>: "<version>\nsha256:<hash of the vendored package>\n"
VERSION_FILE = "dualcrane_version.txt"


def read_fmu_stamp(fmu_path: Path) -> dict:
    """Version stamp of a built FMU: ``version`` (resources/dualcrane_version.txt),
    ``sha256`` of the vendored package, and the modelDescription ``version`` and
    ``generationTool`` attributes. Raises ValueError if the two version records disagree."""
    with zipfile.ZipFile(fmu_path) as zf:
        lines = zf.read(f"resources/{VERSION_FILE}").decode().split()
        root = ET.fromstring(zf.read("modelDescription.xml"))
    stamp = {
        "version": lines[0],
        "sha256": next((ln.split(":", 1)[1] for ln in lines[1:] if ln.startswith("sha256:")), None),
        "xml_version": root.get("version"),
        "generationTool": root.get("generationTool"),
    }
    if stamp["xml_version"] != stamp["version"]:
        raise ValueError(f"{fmu_path}: version.txt {stamp['version']!r} != modelDescription "
                         f"version {stamp['xml_version']!r}")
    return stamp


def read_fmu_version(fmu_path: Path) -> str:
    """The dualcrane version an FMU was built from (a master refuses a mix)."""
    return read_fmu_stamp(fmu_path)["version"]


def check_versions(fmu_paths: Iterable[Path]) -> str:
    """Return the common version of the FMUs or raise ValueError naming the mix."""
    versions = {str(p): read_fmu_version(p) for p in fmu_paths}
    if len(set(versions.values())) > 1:
        raise ValueError(f"FMUs built from different dualcrane versions: {versions}")
    return next(iter(versions.values()))
