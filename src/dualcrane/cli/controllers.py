"""``dualcrane new-controller`` and the user half of ``dualcrane build-fmus PATH...``.

* :func:`add_parser` registers ``new-controller NAME [--from ik|hold] [--out DIR]
  [--readme-only]`` (cli/main.py calls it): a working controller variant folder from the
  templates in ``dualcrane/fmu/templates`` -- the adapter (a ControllerBase controller
  with a tunable gain ``k``), a README with its variable table (generated from the
  adapter's variables) and a test that builds it and runs it on a shipped scenario.
* :func:`build_user_fmus` builds the FMUs of user paths (`dualcrane.fmu.build.build_paths`)
  and prints what it packed and which source folders it used; :func:`announce_shipped`
  says which tree a plain ``dualcrane build-fmus`` builds, and warns when the working
  directory is another dualcrane checkout (its FMUs are NOT the ones built).
"""

from __future__ import annotations

import keyword
import re
import sys
from pathlib import Path

from dualcrane.core.errors import DualCraneError

TEMPLATES = Path(__file__).resolve().parents[1] / "fmu" / "templates"
#: --from: (adapter template, what the variant derives from, what the build packs besides it,
#: what its test sees with the template's default k)
SOURCES = {
    "ik": ("from_ik.py.in", "a subclass of the shipped IKController, itself written on ControllerBase",
           " (with ik_controller.py of the shipped fmus/ packed beside it)",
           "the IK's (k = 1), far below the hold's"),
    "hold": ("from_hold.py.in", "a direct subclass of ControllerBase, like the shipped HoldController", "",
             "the hold's (k = 0)"),
}


class ControllerTemplateError(DualCraneError, ValueError):
    """A refused ``new-controller`` request (bad name, existing files)."""


def class_name(name: str) -> str:
    """``scaled_ik`` -> ``ScaledIk``: the model class (and FMU file) name of a variant."""
    return "".join(part[:1].upper() + part[1:] for part in name.split("_") if part)


def _check_name(name: str) -> None:
    from dualcrane.fmu import build as fmubuild
    if not re.fullmatch(r"[a-z][a-z0-9_]*", name) or keyword.iskeyword(name):
        raise ControllerTemplateError(f"controller name {name!r}: use a lower-case Python identifier such as "
                                      "'scaled_ik' (it names the adapter module, the class is ScaledIk)")
    shipped = {p.stem for d in fmubuild._shipped_module_dirs() for p in d.glob("*.py")}
    if name in shipped or name in sys.stdlib_module_names or name in fmubuild._RESERVED:
        raise ControllerTemplateError(f"controller name {name!r} is taken by a shipped FMU module, the standard "
                                      "library or a dependency: all FMUs share one interpreter, module names must "
                                      "be unique")
    if class_name(name) in ("IKController", "HoldController", "ControllerBase"):
        raise ControllerTemplateError(f"controller name {name!r} gives the class {class_name(name)}, a shipped one")


def _fill(template: str, values: dict) -> str:
    text = (TEMPLATES / template).read_text(encoding="utf-8")
    for key, value in values.items():
        text = text.replace("{{" + key + "}}", value)
    left = re.findall(r"\{\{[A-Z]+\}\}", text)
    if left:  # a template bug, not a user's mistake
        raise RuntimeError(f"{template}: unfilled placeholders {left}")
    return text


def _model_metadata(adapter: Path) -> dict:
    """``fmuvars.metadata`` of an adapter's model, imported in this process and forgotten
    again: its folder and the folders of the modules it imports from a shipped adapter
    folder go on sys.path only for the import, and the modules loaded from them are
    removed from sys.modules afterwards -- an FMU of the same adapter (or of the shipped IK
    it imports) loaded later in this process must not find a module of that name taken by
    other contents (the wrapper refuses that)."""
    from pythonfmu.builder import get_model_class

    from dualcrane.fmu import build as fmubuild
    from dualcrane.fmu import runtime as fmuvars
    folders = [adapter.parent] + [p.parent for p in fmubuild.imported_modules(adapter)]
    saved_path, before = list(sys.path), set(sys.modules)
    sys.path[:0] = [str(f) for f in dict.fromkeys(folders)]
    try:
        cls = get_model_class(adapter)
        return fmuvars.metadata(cls(instance_name="table", resources=str(adapter.parent)))
    finally:
        sys.path[:] = saved_path
        roots = [f.resolve() for f in folders]
        for name in set(sys.modules) - before:
            origin = getattr(sys.modules[name], "__file__", None)
            if origin and any(Path(origin).resolve().parent == r for r in roots):
                del sys.modules[name]


def _start_text(m: dict) -> str:
    value = m.get("value", m.get("start"))
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def variable_table(adapter: Path) -> str:
    """The markdown variable table of an adapter (name, causality, variability, unit,
    start, description), in value-reference order, from the variables it registers."""
    adapter = Path(adapter).resolve()
    meta = _model_metadata(adapter)
    rows = ["| name | causality | variability | unit | start | description |",
            "| --- | --- | --- | --- | --- | --- |"]
    for m in meta["variables"]:
        unit = m["unit"] if m["kind"] == "Real" else f"– ({m['kind']})"
        start = _start_text(m) if m["causality"] in ("parameter", "input") else ""
        rows.append(f"| `{m['name']}` | {m['causality']} | {m['variability']} | {unit} | {start} | "
                    f"{m['description'].replace('|', '/')} |")
    return "\n".join(rows) + "\n"


def new_controller(name: str, source: str = "ik", out: Path | None = None, *, readme_only: bool = False) -> Path:
    """Write the variant folder ``<out>/<name>/`` (default out: the working directory):
    ``<name>.py`` (class ``class_name(name)``), ``README.md``, ``test_<name>.py``.
    Refuses to overwrite files; ``readme_only`` regenerates the README's variable table
    of an existing folder."""
    _check_name(name)
    if source not in SOURCES:
        raise ControllerTemplateError(f"--from {source!r}: choose one of {', '.join(SOURCES)}")
    folder = (Path(out) if out else Path.cwd()) / name
    adapter, readme, test = folder / f"{name}.py", folder / "README.md", folder / f"test_{name}.py"
    template, base, packs, expect = SOURCES[source]
    cls = class_name(name)
    values = {"NAME": name, "CLASS": cls, "FOLDER": str(folder), "PARENT": str(folder.parent), "FROM": source,
              "BASE": base, "PACKS": packs, "EXPECT": expect,
              "DOCS": str(Path(__file__).resolve().parents[3] / "fmus" / "README.md") + "#controller-variants"}
    if readme_only:
        if not adapter.is_file():
            raise ControllerTemplateError(f"{adapter}: no such adapter (write the folder first, without "
                                          "--readme-only)")
    else:
        existing = [p for p in (adapter, readme, test) if p.exists()]
        if existing:
            raise ControllerTemplateError(f"{existing[0]} exists: new-controller never overwrites files (choose "
                                          "another NAME or --out, or --readme-only to regenerate the README)")
        folder.mkdir(parents=True, exist_ok=True)
        adapter.write_text(_fill(template, values), encoding="utf-8")
        test.write_text(_fill("test_variant.py.in", values), encoding="utf-8")
    readme.write_text(_fill("README.md.in", {**values, "TABLE": variable_table(adapter)}), encoding="utf-8")
    return folder


def cmd_new_controller(args) -> int:
    folder = new_controller(args.name, args.source, Path(args.out) if args.out else None,
                            readme_only=args.readme_only)
    name = args.name
    if args.readme_only:
        print(f"{folder / 'README.md'}: variable table regenerated")
        return 0
    print(f"wrote {folder}/: {name}.py (class {class_name(name)}), README.md, test_{name}.py")
    print(f"next: dualcrane build-fmus {folder} --out DIR   and   python -m pytest {folder}")
    return 0


def add_parser(sub) -> None:
    """Register ``new-controller`` on the CLI's subparsers (cli/main.py)."""
    n = sub.add_parser(
        "new-controller", help="write a working controller variant folder (adapter, README, test)",
        description="A controller variant on dualcrane.fmu.controller.ControllerBase: NAME/NAME.py (one method, "
                    "commands(u), and a tunable gain k as the example), README.md with its variable table, and "
                    "test_NAME.py, which builds it, runs 3 s of the default run with it and checks one number. "
                    "Build it with `dualcrane build-fmus NAME/`.")
    n.add_argument("name", help="lower-case Python identifier, e.g. scaled_ik (module scaled_ik, class ScaledIk)")
    n.add_argument("--from", dest="source", choices=tuple(SOURCES), default="ik",
                   help="ik (default): subclass the shipped IK controller (k = 1 is the IK); hold: subclass the "
                        "base directly (k = 0 is the hold controller)")
    n.add_argument("--out", default=None, help="parent folder of NAME/ (default: the working directory)")
    n.add_argument("--readme-only", action="store_true",
                   help="only regenerate README.md's variable table of an existing NAME/ folder")
    n.set_defaults(func=cmd_new_controller)


# --------------------------------------------------------------------------------------
# dualcrane build-fmus
# --------------------------------------------------------------------------------------
def build_user_fmus(paths, out: Path, *, version: str | None = None, wrapper: str | None = None,
                    stream=None) -> list[Path]:
    """``dualcrane build-fmus PATH...``: build exactly the FMUs of these paths (adapter
    files, variant folders, folders laid out like fmus/) into ``out``, printing for each
    the adapter, what was packed and the source folders used (and, once, the core).
    A path without an adapter is a BuildPathError (DualCraneError: the CLI prints it)."""
    from dualcrane.fmu import build as fmubuild
    stream = stream or sys.stderr
    records = fmubuild.build_paths([Path(p) for p in paths], Path(out), version=version, wrapper=wrapper)
    for r in records:
        packed = ", ".join(p.name for p in r["packed"]) or "nothing else"
        print(f"{r['fmu'].name}: adapter {r['adapter']}; packed {packed}; source folders "
              f"{', '.join(str(s) for s in r['sources'])}", file=stream)
    if records:
        print(f"core and FMU runtime vendored from {records[0]['core']}", file=stream)
    return [r["fmu"] for r in records]


def _checkout_of(path: Path) -> Path | None:
    """The dualcrane source checkout holding ``path`` (pyproject.toml, fmus/, src/dualcrane/)."""
    for parent in [path, *path.parents]:
        if (parent / "pyproject.toml").is_file() and (parent / "fmus").is_dir() \
                and (parent / "src" / "dualcrane").is_dir():
            return parent.resolve()
    return None


def announce_shipped(fmus_dir: Path | None = None, stream=None) -> None:
    """For a plain ``dualcrane build-fmus`` (no PATH): print which adapter tree and core it
    builds, and warn when the working directory is a different dualcrane checkout -- a
    clone's own fmus/ are built only by that clone's dualcrane or by `build-fmus PATH`."""
    from dualcrane.fmu import build as fmubuild
    stream = stream or sys.stderr
    tree = Path(fmus_dir).resolve() if fmus_dir else fmubuild.FMUS_DIR
    print(f"building the FMUs of {tree} (core and FMU runtime from {fmubuild.PACKAGE_DIR})", file=stream)
    here = _checkout_of(Path.cwd().resolve())
    if fmus_dir is None and here is not None and here != fmubuild.PROJECT_ROOT.resolve():
        print(f"warning: the working directory is the dualcrane checkout {here}, but this dualcrane runs from "
              f"{fmubuild.PROJECT_ROOT}: its FMUs are built, not {here / 'fmus'}'s; run that checkout's own dualcrane "
              f"(e.g. {here / '.venv/bin/dualcrane'}, or `pip install -e {here}`)", file=sys.stderr)
