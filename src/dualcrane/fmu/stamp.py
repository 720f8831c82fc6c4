"""The version stamp of a built dualcrane FMU (stdlib only): what a master reads to refuse
FMUs built from different sources, without importing the build tooling.

``resources/dualcrane_version.txt`` of an FMU::

    0.1.0+g3f9bbdd.dirty                 the version: package version + git commit (+ .dirty)
    sha256:<64 hex>                      hash of the vendored tree (core + FMU runtime sources)
    package:dualcrane_<first 12 hex>     the name the FMU imports its vendored copy under
    source:<folder>                      the folder of the adapter it was built from (for the
                                         rebuild advice; FMUs built before #17 have none)

The version says where the sources came from; the sha256 says what the FMU runs, and it is
what the checks compare (two builds of the same core from different commits agree, a
variant with its own version string is not refused for that). The modelDescription
``version`` attribute carries the same version.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path
from typing import Iterable
from xml.etree import ElementTree as ET

#: ``__version__ = "..."`` in a package's __init__.py, read without importing it
VERSION_RE = re.compile(r"""^__version__\s*=\s*['"]([^'"]+)['"]""", re.M)
#: resources/<VERSION_FILE>: "<version>\nsha256:<hash>\npackage:<vendored package name>\n"
VERSION_FILE = "dualcrane_version.txt"
#: how to rebuild, for the messages of every check that refuses a build mix
REBUILD_HINT = ("rebuild them from one source: `dualcrane build-fmus` for the shipped FMUs, "
                "`dualcrane build-fmus PATH/adapter.py` (or the adapter's folder) for a user's FMU")


def vendored_name(sha256: str) -> str:
    """The module name an FMU imports its vendored package under: ``dualcrane_`` + the
    first 12 hex digits of the vendored tree's sha256 (unique to the sources it runs)."""
    return "dualcrane_" + sha256[:12]


def stamp_text(version: str, sha256: str, package: str, source: str | None = None) -> str:
    """The text of ``resources/dualcrane_version.txt`` (``source``: the adapter's folder)."""
    return f"{version}\nsha256:{sha256}\npackage:{package}\n" + (f"source:{source}\n" if source else "")


def parse_stamp(text: str) -> dict:
    """``{"version", "sha256", "package", "source"}`` of a stamp file's text (None for a
    missing line; FMUs built before the vendored copy was renamed have no ``package:`` line,
    before #17 no ``source:``)."""
    lines = text.splitlines()
    fields = dict(ln.split(":", 1) for ln in lines[1:] if ":" in ln)
    return {"version": lines[0].strip() if lines else None, "sha256": fields.get("sha256"),
            "package": fields.get("package"), "source": fields.get("source")}


def read_fmu_stamp(fmu_path: Path) -> dict:
    """Version stamp of a built FMU: ``version``, ``sha256`` of the vendored tree and the
    vendored ``package`` name (resources/dualcrane_version.txt), and the modelDescription
    ``version`` and ``generationTool`` attributes. Raises ValueError if the two version
    records disagree."""
    with zipfile.ZipFile(fmu_path) as zf:
        stamp = parse_stamp(zf.read(f"resources/{VERSION_FILE}").decode())
        root = ET.fromstring(zf.read("modelDescription.xml"))
    stamp["xml_version"] = root.get("version")
    stamp["generationTool"] = root.get("generationTool")
    if stamp["xml_version"] != stamp["version"]:
        raise ValueError(f"{fmu_path}: version.txt {stamp['version']!r} != modelDescription "
                         f"version {stamp['xml_version']!r}")
    return stamp


def read_fmu_version(fmu_path: Path) -> str:
    """The version stamp of an FMU (package version + git commit it was built from)."""
    return read_fmu_stamp(fmu_path)["version"]


def _shipped(source: str | None) -> bool:
    """Whether an adapter folder is one of a dualcrane checkout's shipped ones (fmus/<name>,
    next to src/dualcrane): those are rebuilt by a plain `dualcrane build-fmus`."""
    if not source:
        return True
    folder = Path(source)
    return folder.parent.name == "fmus" and (folder.parent.parent / "src" / "dualcrane").is_dir()


def rebuild_advice(stamps: dict) -> str:
    """How to rebuild a mix of FMUs ({path: stamp}) from one source: the general rule, then
    the command for every user FMU whose stamp names its source folder."""
    user = [(p.name, s["source"]) for p, s in stamps.items() if not _shipped(s.get("source"))]
    advice = REBUILD_HINT
    if user:
        advice += " (here: " + "; ".join(f"`dualcrane build-fmus {src}` for {name}" for name, src in user) + ")"
    return advice


def check_versions(fmu_paths: Iterable[Path]) -> str | None:
    """Refuse FMUs that run different cores: compare the sha256 of their vendored trees
    (not their version strings: a variant with its own version is accepted). Returns the
    common sha256 (None for no FMUs), or raises ValueError naming each FMU's version and
    core hash, and how to rebuild -- with the `dualcrane build-fmus PATH` of each user FMU
    whose stamp names its folder (`rebuild_advice`)."""
    stamps = {Path(p): read_fmu_stamp(p) for p in fmu_paths}
    hashes = {s["sha256"] for s in stamps.values()}
    if len(hashes) > 1:
        listing = ", ".join(f"{p.name}: {s['version']} (core {(s['sha256'] or 'unknown')[:12]})"
                            for p, s in stamps.items())
        raise ValueError(f"FMUs built from different dualcrane sources ({listing}); {rebuild_advice(stamps)}")
    return next(iter(hashes), None)
