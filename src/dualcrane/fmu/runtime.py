"""Helpers for the FMU adapter scripts under ``fmus/<name>/<adapter>.py``.

Only adapters (and :mod:`dualcrane.fmu.build`) import this module; the physics core never
does. pythonfmu is imported lazily inside the functions, so the module itself imports
without pythonfmu (the build tooling reads :data:`UNITS` from here).

What it provides (each item works around a pythonfmu 0.7.0 behaviour, noted inline):

* :func:`register` -- declare an FMI variable with its SI unit and description.
  The unit/description map is recorded on the instance and read back by the build
  step, which injects ``<UnitDefinitions>`` and ``unit=``/``displayUnit=`` into
  modelDescription.xml (pythonfmu 0.7.0's ``Real`` has no unit support).
* :class:`FmuStateMixin` -- deep-copying ``fmi2Get/SetFMUstate`` (and pickle-based
  serialization) for adapters with internal (numpy) state.
* :func:`fail`, :func:`discard`, :func:`report`, :func:`check_parameter`,
  :func:`check_finite_inputs`, :func:`guarded` -- error reporting that names the
  variable and the time.
* :func:`bootstrap` -- checks that the adapter runs the package its FMU vendors, keeps
  that package's search path on a live copy, and holds the balancing reference for
  pythonfmu's per-instantiation ``Py_DECREF`` of the adapter module's globals (call it at
  the top of every adapter file, before anything else).

Inside an FMU this module is not ``dualcrane.fmu.runtime``: the build
(`dualcrane.fmu.build`) vendors the core and the FMU runtime as
``resources/dualcrane_<first 12 hex of their sha256>/`` and renames the name ``dualcrane``
(the NAME tokens; strings and comments are left alone) in their code and in the adapter
and helper modules, so the adapter's ``from dualcrane.fmu import runtime as fmuvars``
imports ``dualcrane_<hash>.fmu.runtime`` of its own FMU. The host process's ``dualcrane``
(a master, the tests) is never imported or changed by an FMU, and FMUs of different
builds run side by side in one process, each on its own code.

A crane controller is not written from scratch but on :mod:`dualcrane.fmu.controller`
(``ControllerBase``: override ``commands(u)``; fmus/README.md, "Controller variants").

Minimal adapter (see ``fmus/_toy/toy.py`` for a complete one)::

    import math
    import numpy as np
    from pythonfmu import Fmi2Slave
    from dualcrane.fmu import runtime as fmuvars

    fmuvars.bootstrap(__file__)          # runs the FMU's own copy; pythonfmu keep-alive

    class Lag(fmuvars.FmuStateMixin, Fmi2Slave):   # mixin first
        description = "First-order lag"
        STATE_ATTRS = ("x",)             # internal state deep-copied by get/set FMU state

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.x = np.zeros(1)
            self.t0 = 0.0
            fmuvars.register(self, "tau", "parameter", "fixed", "s", "Time constant", 1.0)
            fmuvars.register(self, "u", "input", "continuous", "m", "Set-point", 0.0)
            fmuvars.register(self, "y", "output", "continuous", "m", "Lagged value",
                             getter=lambda: float(self.x[0]), depends_on=())

        def setup_experiment(self, start_time, stop_time=None, tolerance=None):
            self.t0 = start_time

        @fmuvars.guarded
        def exit_initialization_mode(self):
            fmuvars.check_parameter(self, "tau", fmuvars.is_positive_finite,
                                    "finite and > 0", time=self.t0)

        @fmuvars.guarded
        def do_step(self, current_time, step_size):
            fmuvars.check_finite_inputs(self, ("u",), time=current_time)  # -> fmi2Error
            a = math.exp(-step_size / self.tau)
            self.x[0] = self.u + (self.x[0] - self.u) * a
            return True

Rules: the adapter file name must be unique across all FMUs and not shadow a module
(the wrapper imports it by module name into the one shared interpreter; two FMUs whose
adapter or helper modules share a name must come from one build); keep all model state on
``self`` (the module and class are shared by all instances in a process); reach the
package through import statements and names (``import dualcrane...``,
``from dualcrane... import``), never through strings such as
``importlib.import_module("dualcrane.x")``, which the build does not rename (it refuses them).

Status codes depend on the FMU's binary (``fmubuild.build_fmu(wrapper=...)``): with our
own wrapper (``fmus/_wrapper/pyfmi2.c``, the default) an exception -- e.g. from
:func:`fail` -- makes the FMI function return **fmi2Error** and its text is logged; with
pythonfmu 0.7.0's prebuilt binary it is **fmi2Fatal** and only what was logged before
the raise reaches the importer (so :func:`fail` logs first). A false ``do_step`` result
is fmi2Discard with both.
"""

from __future__ import annotations

import copy
import functools
import math
import pickle
import re
from pathlib import Path
from typing import Any, Callable, Iterable, NoReturn

from dualcrane.core import units as _units
from dualcrane.fmu.stamp import VERSION_FILE, parse_stamp

__all__ = [
    "UNITS",
    "FmuError",
    "FmuStateMixin",
    "register",
    "metadata",
    "fail",
    "discard",
    "report",
    "check_parameter",
    "check_finite_inputs",
    "is_positive_finite",
    "is_finite",
    "guarded",
    "bootstrap",
]

# --------------------------------------------------------------------------------------
# SI units, in the form the FMU build writes them: name -> (BaseUnit exponents, display
# units {name: (factor, offset)}, default display unit or None), FMI 2.0:
# value_in_display_unit = factor * value + offset.  Derived from the one unit table.
# --------------------------------------------------------------------------------------
UNITS: dict[str, tuple[dict[str, int], dict[str, tuple[float, float]], str | None]] = {
    u.name: (u.base, ({_units.DISPLAY[u.name]: (1.0 / _units.UNITS[_units.DISPLAY[u.name]].factor, 0.0)}
                      if u.name in _units.DISPLAY else {}), _units.DISPLAY.get(u.name))
    for u in _units.UNITS.values() if u.is_si
}

# FMI 2.0 table of legal (causality, variability) -> (allowed initial values, default)
_INITIAL: dict[tuple[str, str], tuple[frozenset, str | None]] = {
    ("parameter", "fixed"): (frozenset({"exact"}), "exact"),
    ("parameter", "tunable"): (frozenset({"exact"}), "exact"),
    ("calculatedParameter", "fixed"): (frozenset({"calculated", "approx"}), "calculated"),
    ("calculatedParameter", "tunable"): (frozenset({"calculated", "approx"}), "calculated"),
    ("input", "discrete"): (frozenset(), None),
    ("input", "continuous"): (frozenset(), None),
    ("output", "constant"): (frozenset({"exact"}), "exact"),
    ("output", "discrete"): (frozenset({"calculated", "exact", "approx"}), "calculated"),
    ("output", "continuous"): (frozenset({"calculated", "exact", "approx"}), "calculated"),
    ("local", "constant"): (frozenset({"exact"}), "exact"),
    ("local", "fixed"): (frozenset({"calculated", "approx"}), "calculated"),
    ("local", "tunable"): (frozenset({"calculated", "approx"}), "calculated"),
    ("local", "discrete"): (frozenset({"calculated", "exact", "approx"}), "calculated"),
    ("local", "continuous"): (frozenset({"calculated", "exact", "approx"}), "calculated"),
}

_META_ATTR = "_fmuvars_meta"
_KINDS = ("Real", "Integer", "Boolean", "String")
_DEFAULT_VALUE = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}


#: The crane geometry parameters shared by the plant and the controllers (name, unit,
#: description); the defaults are `dualcrane.core.geometry.CraneGeometry`'s.
GEOMETRY_PARAMETERS = (
    ("ds1", "m", "distance from the ship-frame origin (point 1) to the crane 1 jib hinge (point 2), along +x"),
    ("ds2", "m", "distance from the ship-frame origin to the crane 2 jib hinge (point 3), along -x"),
    ("Lb1", "m", "jib length of crane 1 (24 sqrt(2) m, docs/errata.md#e1)"),
    ("Lb2", "m", "jib length of crane 2"),
    ("dp1", "m", "payload centre of mass to end 6, where hoist cable 1 is attached"),
    ("dp2", "m", "payload centre of mass to end 7, where hoist cable 2 is attached"),
    ("mp", "kg", "payload mass"),
    ("Jp", "kg.m2", "payload moment of inertia about its centre of mass"),
    ("g", "m/s2", "gravitational acceleration (acts along +z, down)"),
)


def geometry_parameters(notes: dict | None = None) -> tuple:
    """(name, unit, description, default) of the crane geometry, with ``notes[name]``
    appended to a description (what this FMU does with the value)."""
    from dualcrane.core.geometry import CraneGeometry
    g = CraneGeometry()
    notes = notes or {}
    return tuple((n, u, d + notes.get(n, ""), getattr(g, n)) for n, u, d in GEOMETRY_PARAMETERS)


def default_initial(causality: str, variability: str) -> str | None:
    """FMI 2.0 default of the ``initial`` attribute (None where it must be absent)."""
    return _INITIAL[(causality, variability)][1]


class FmuError(RuntimeError):
    """Raised by :func:`fail`: fmi2Error with our wrapper (fmi2Fatal with pythonfmu 0.7.0's)."""


def _attr_name(name: str) -> str:
    attr = re.sub(r"\W", "_", name)
    if not attr.isidentifier():
        attr = "v_" + attr
    return attr


def register(
    fmu,
    name: str,
    causality: str,
    variability: str | None,
    unit: str | None,
    description: str,
    start: Any = None,
    *,
    kind: str = "Real",
    initial: str | None = None,
    display_unit: str | None = None,
    attr: str | None = None,
    getter: Callable[[], Any] | None = None,
    setter: Callable[[Any], None] | None = None,
    depends_on: Iterable[str] | None = None,
):
    """Register one FMI variable on ``fmu`` (a pythonfmu ``Fmi2Slave``) with unit metadata.

    Args:
        name: FMI variable name (structured naming, e.g. ``"crane1.luff"``).
        causality: ``parameter | calculatedParameter | input | output | local``.
        variability: ``constant | fixed | tunable | discrete | continuous``; None picks
            ``fixed`` for parameters, ``continuous`` for Real, ``discrete`` otherwise.
        unit: SI unit name, a key of :data:`UNITS` (required for Real, must be None for
            Integer/Boolean/String, which have no unit in FMI 2.0).
        description: non-empty human-readable description (required).
        start: start value; written to the bound attribute when given.
        kind: ``Real | Integer | Boolean | String``.
        initial: FMI ``initial`` attribute (default: FMI 2.0 table).
        display_unit: display unit name; default is the unit's default (``deg`` family for
            angles); pass ``""`` for none.
        attr: Python attribute bound to the variable (default: ``name`` with non-word
            characters replaced by ``_``). Ignored when ``getter`` is given.
        getter/setter: custom accessors (e.g. an output computed from internal state).
        depends_on: for outputs, names of the inputs the output depends on *directly*
            within a step (``()`` = no direct feed-through). None = unknown (depends on all).

    Returns:
        the pythonfmu ``ScalarVariable``.
    """
    import pythonfmu.variables as pv
    from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Variability

    if kind not in _KINDS:
        raise ValueError(f"{name}: kind must be one of {_KINDS}, not {kind!r}")
    if not description or not str(description).strip():
        raise ValueError(f"{name}: every FMU variable needs a description")
    if variability is None:
        variability = "fixed" if "arameter" in causality else (
            "continuous" if kind == "Real" else "discrete")
    if kind != "Real" and variability == "continuous":
        raise ValueError(f"{name}: only Real variables can be continuous")
    key = (causality, variability)
    if key not in _INITIAL:
        raise ValueError(f"{name}: illegal causality/variability combination {key}")
    allowed, _ = _INITIAL[key]
    if initial is not None and initial not in allowed:
        raise ValueError(f"{name}: initial={initial!r} not allowed for {key} (allowed: {sorted(allowed)})")
    if kind == "Real":
        if unit not in UNITS:
            raise ValueError(f"{name}: unit {unit!r} is not in fmuvars.UNITS ({sorted(UNITS)})")
        displays, default_display = UNITS[unit][1], UNITS[unit][2]
        if display_unit is None:
            display_unit = default_display
        elif display_unit == "":
            display_unit = None
        if display_unit is not None and display_unit not in displays:
            raise ValueError(f"{name}: display unit {display_unit!r} not defined for {unit!r}")
    elif unit is not None or display_unit:
        raise ValueError(f"{name}: FMI 2.0 {kind} variables carry no unit")
    if depends_on is not None:
        if causality != "output":
            raise ValueError(f"{name}: depends_on is only meaningful for outputs")
        depends_on = list(depends_on)

    meta = fmu.__dict__.setdefault(_META_ATTR, {})
    if name in meta:
        raise ValueError(f"{name}: registered twice")

    if getter is None:
        attr = attr or _attr_name(name)
        if start is not None:
            setattr(fmu, attr, start)
        elif not hasattr(fmu, attr):
            setattr(fmu, attr, _DEFAULT_VALUE[kind])
        getter = lambda: getattr(fmu, attr)  # noqa: E731
        if setter is None and variability != "constant":
            setter = lambda v: setattr(fmu, attr, v)  # noqa: E731
    else:
        attr = None

    cls = getattr(pv, kind)
    var = cls(
        name,
        start=start,
        causality=Fmi2Causality[causality],
        variability=Fmi2Variability[variability],
        initial=Fmi2Initial[initial] if initial else None,
        description=description,
        getter=getter,
        setter=setter,
    )
    fmu.register_variable(var, nested=False)
    meta[name] = {
        "name": name,
        "kind": kind,
        "causality": causality,
        "variability": variability,
        "initial": initial,
        "unit": unit,
        "display_unit": display_unit,
        "description": str(description),
        "start": start,
        "attr": attr,
        "depends_on": depends_on,
    }
    return var


def metadata(fmu) -> dict:
    """What the build step needs: per-variable unit/description map plus model flags."""
    cls = type(fmu)
    doc = (cls.__doc__ or "").strip().splitlines()
    variables = list(copy.deepcopy(fmu.__dict__.get(_META_ATTR, {})).values())
    by_name = {v.name: v for v in getattr(fmu, "vars", {}).values()}
    for m in variables:  # current value = what pythonfmu writes as start (16 digits only)
        try:
            m["value"] = by_name[m["name"]].getter()
        except Exception:  # noqa: BLE001 - e.g. outputs not computable before initialization
            m["value"] = None
    return {
        "class": cls.__name__,
        "description": getattr(cls, "description", None) or (doc[0] if doc else None),
        "state": isinstance(fmu, FmuStateMixin),
        "variables": variables,
    }


# --------------------------------------------------------------------------------------
# FMU state
# --------------------------------------------------------------------------------------
class FmuStateMixin:
    """Deep-copying FMU state for pythonfmu 0.7.0 (put it *before* ``Fmi2Slave`` in the bases).

    pythonfmu's C wrapper calls ``instance._get_fmu_state()`` for fmi2GetFMUstate and keeps
    the returned Python object as the opaque ``fmi2FMUstate``; fmi2SetFMUstate calls
    ``instance._set_fmu_state(obj)``; fmi2FreeFMUstate DECREFs it; (de)serialization calls
    the *class* methods ``_fmu_state_to_bytes`` / ``_fmu_state_from_bytes``. The base
    implementation stores only the getter values of registered variables (and JSON for
    serialization, which fails for numpy arrays).

    Here the state is ``{"variables": <attributes bound by register()>, "internal":
    self.fmu_get_state()}``, deep-copied on save *and* on restore (so restoring the same
    state twice works although the model mutates arrays in place). By default
    ``fmu_get_state`` collects the attributes named in ``STATE_ATTRS``; override
    ``fmu_get_state``/``fmu_set_state`` for anything else. Serialization uses pickle:
    only deserialize states produced by the same FMU build (the pickled classes live in
    the build's ``dualcrane_<hash>`` package).

    ``__init__`` also puts this instance's copy of the vendored package first on that
    package's search path (:func:`use_vendored`).
    """

    STATE_ATTRS: tuple[str, ...] = ()

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        use_vendored(kwargs.get("resources"))

    def fmu_get_state(self) -> dict:
        return {a: getattr(self, a) for a in self.STATE_ATTRS}

    def fmu_set_state(self, state: dict) -> None:
        for a, v in state.items():
            setattr(self, a, v)

    def _get_fmu_state(self) -> dict:
        meta = self.__dict__.get(_META_ATTR, {})
        bound = {m["attr"]: getattr(self, m["attr"]) for m in meta.values() if m["attr"]}
        return copy.deepcopy({"variables": bound, "internal": self.fmu_get_state()})

    def _set_fmu_state(self, state: dict) -> None:
        state = copy.deepcopy(state)
        for a, v in state["variables"].items():
            setattr(self, a, v)
        self.fmu_set_state(state["internal"])

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict:
        return pickle.loads(data)


# --------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------
# pythonfmu 0.7.0 bug: after a Python exception the C wrapper DECREFs the model class,
# the instance and its log queue once in handle_py_exception() and once more in
# fmi2FreeInstance -> use-after-free (segfault after ~3 failed instances in one process).
# fail() compensates by keeping one extra reference to each (a small, deliberate leak).
# Our own wrapper has no such bug; the keep-alive is then just that small leak (an FMU
# does not know which binary runs it, and the pythonfmu fallback still needs it).
_KEEPALIVE: list = []


def _format(fmu, message: str, time: float | None) -> str:
    where = "initialization" if time is None else f"t={float(time)!r}"  # shortest round-trip
    return f"{getattr(fmu, 'instance_name', '?')} ({type(fmu).__name__}) at {where}: {message}"


def _log(fmu, text: str, status_name: str) -> None:
    from pythonfmu.enums import Fmi2Status

    status = Fmi2Status[status_name]
    # FMI 2.0 loggers treat the message as a printf format string (pythonfmu passes it as
    # such), so a literal '%' must be doubled.
    fmu.log(text.replace("%", "%%"), status, f"logStatus{status_name.capitalize()}")


def fail(fmu, message: str, *, time: float | None = None) -> NoReturn:
    """Abort the current FMI call: log ``message`` with status fmi2Error, then raise.

    Our wrapper returns **fmi2Error** and does not log the exception a second time (it
    recognizes the text already logged with status >= fmi2Error); error messages reach
    the importer's logger whatever ``loggingOn`` says. With pythonfmu 0.7.0's binary
    every Python exception makes the FMI function return **fmi2Fatal** and the exception
    text itself is lost ("unknown error"), which is why the message is logged first;
    there, log messages reach the logger only with ``loggingOn=fmi2True``.
    """
    text = _format(fmu, message, time)
    _log(fmu, text, "error")
    _KEEPALIVE.append((type(fmu), fmu, getattr(fmu, "log_queue", None)))
    raise FmuError(text)


def discard(fmu, message: str, *, time: float | None = None) -> bool:
    """For ``do_step``: log with status fmi2Discard and return False (``return discard(...)``).

    Both wrappers map a falsy ``do_step`` result to fmi2Discard (fmi2GetBooleanStatus
    (fmi2Terminated) is false with ours, true with pythonfmu's); the instance stays usable
    (e.g. retry with a smaller step or after changing a tunable parameter). For invalid
    inputs use :func:`fail` / :func:`check_finite_inputs` (fmi2Error) instead.
    """
    _log(fmu, _format(fmu, message, time), "discard")
    return False


def report(fmu, message: str, *, status: str = "warning", time: float | None = None) -> str:
    """Log ``message`` (formatted like :func:`fail`: instance, class, time) with the given
    status (``ok | warning | discard | error``) without changing the call's return status;
    e.g. from a getter that returns NaN instead of failing the whole fmi2GetReal.
    Returns the formatted text."""
    text = _format(fmu, message, time)
    _log(fmu, text, status)
    return text


def is_finite(v) -> bool:
    return math.isfinite(v)


def is_positive_finite(v) -> bool:
    return math.isfinite(v) and v > 0


def _value(fmu, name: str):
    for var in fmu.vars.values():
        if var.name == name:
            return var.getter()
    raise KeyError(f"no FMU variable named {name!r}")


def check_parameter(fmu, name: str, predicate: Callable[[Any], bool], requirement: str,
                    *, time: float | None = None) -> None:
    """``fail`` unless ``predicate(value of variable name)`` is true (exceptions count as false)."""
    value = _value(fmu, name)
    try:
        ok = bool(predicate(value))
    except Exception:  # noqa: BLE001
        ok = False
    if not ok:
        fail(fmu, f"parameter '{name}' = {value!r} is invalid: must be {requirement}", time=time)


def check_finite_inputs(fmu, names: Iterable[str], *, time: float | None = None,
                        what: str = "step not taken") -> None:
    """``fail`` (-> fmi2Error) naming every variable of ``names`` whose current value is
    not finite: "input(s) not finite: u=nan, v=inf; <what>" at ``time``."""
    by_name = {var.name: var for var in fmu.vars.values()}
    bad = []
    for name in names:
        if name not in by_name:
            raise KeyError(f"no FMU variable named {name!r}")
        value = by_name[name].getter()
        try:
            ok = math.isfinite(value)
        except TypeError:
            ok = False
        if not ok:
            bad.append(f"{name}={value!r}")
    if bad:
        fail(fmu, f"input(s) not finite: {', '.join(bad)}; {what}", time=time)


def guarded(method):
    """Decorator for adapter methods: any unexpected exception is logged (type, text,
    method, time) through :func:`fail` so that the host sees the cause."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except FmuError:
            raise
        except Exception as exc:  # noqa: BLE001
            time = args[0] if method.__name__ == "do_step" and args else None
            fail(self, f"{method.__name__} raised {type(exc).__name__}: {exc}", time=time)

    return wrapper


# --------------------------------------------------------------------------------------
# The vendored package
# --------------------------------------------------------------------------------------
#: This module's top-level package: ``dualcrane`` in a checkout or installation, the
#: build-unique ``dualcrane_<12 hex>`` inside an FMU (the build renames the vendored copy).
_PACKAGE = __name__.partition(".")[0]

#: One reference to an adapter module's globals per execution of the adapter file (see bootstrap).
_GLOBALS_KEEPALIVE: list = []


def _read_stamp(resources: Path) -> dict | None:
    try:
        text = (resources / VERSION_FILE).read_text(encoding="utf-8")
    except OSError:
        return None
    return parse_stamp(text)


def bootstrap(adapter_file: str) -> str:
    """Call at the top of an adapter: ``fmuvars.bootstrap(__file__)``.

    Inside an FMU the adapter lives in ``<unzip>/resources`` next to its vendored package,
    ``dualcrane_<first 12 hex of its sha256>/``: the build (`dualcrane.fmu.build`) renames
    the name ``dualcrane`` in the code of the vendored files, the adapter and its helper
    modules, so ``from dualcrane.fmu import runtime`` in the adapter's source is
    ``from dualcrane_<hash>.fmu import runtime`` in the FMU, and the FMU runs the code it
    ships whatever the host process has imported (the host's ``dualcrane`` is never
    imported or changed by an FMU). FMUs of different builds have different package names
    and run side by side; FMUs of one build share one copy (same name, same bytes).

    This function refuses (ImportError -> fmi2Instantiate returns NULL with a fatal log)
    an adapter that does not run the package its FMU vendors: an FMU built before the
    renaming (it would run the host's ``dualcrane``), or an adapter that reached the
    package by a route the build cannot rename (e.g. ``importlib.import_module`` of a
    string). It keeps the vendored package's search path on a live copy
    (:func:`use_vendored`).

    It also works around a pythonfmu 0.7.0 reference-counting bug: at every
    fmi2Instantiate the C wrapper re-executes the adapter file in the module's globals
    and then ``Py_DECREF``s that dict although ``PyModule_GetDict`` returned a *borrowed*
    reference. An adapter whose own code holds few references to its globals (e.g. a
    class without methods, like the actuator adapters) has its module dict freed after
    one or two instantiations -> segfault or "Failed to instantiate model" later. Each
    call keeps one extra reference to the caller's globals (called once per execution
    of the adapter file, i.e. once per instantiation), which balances that DECREF.
    Our own wrapper imports the adapter module once and never re-executes it, so there
    the function runs once per process and the extra reference is harmless.

    Returns the directory this runtime's package is imported from (first on its path).
    """
    import sys

    _GLOBALS_KEEPALIVE.append(sys._getframe(1).f_globals)
    resources = Path(adapter_file).resolve().parent
    stamp = _read_stamp(resources)
    if stamp is not None and stamp["package"] != _PACKAGE:  # an FMU's adapter, not a source folder
        here = Path(__file__).resolve().parent.parent
        if stamp["package"] is None:
            what = ("the FMU was built before dualcrane.fmu.build renamed the vendored copy, so its "
                    "adapter imports the host's package under the plain name")
        else:
            what = (f"the FMU vendors {stamp['package']}, but the adapter reached {_PACKAGE} by a route the build "
                    "does not rename (import the package with import statements, not by a string)")
        raise ImportError(
            f"{adapter_file}: the adapter runs {_PACKAGE}.fmu.runtime from {here}, not the code its FMU ships: "
            f"{what}; rebuild the FMU: `dualcrane build-fmus` for the shipped FMUs, "
            "`dualcrane build-fmus PATH/adapter.py` (or the adapter's folder) for a user's FMU")
    use_vendored(resources)
    return str(sys.modules[_PACKAGE].__path__[0])


def use_vendored(resources) -> None:
    """Put the vendored copy in ``<resources>/dualcrane_<hash>`` first on the search path of
    its package and sub-packages (``__path__``) and drop directories that no longer exist;
    nothing happens unless ``resources`` belongs to an FMU that vendors this very package
    (its stamp names it), so the host's own ``dualcrane`` is never touched.

    Called by :func:`bootstrap` and at every instantiation (``FmuStateMixin.__init__``):
    FMUs of one build share their package (and our wrapper imports an adapter module only
    once per process), so a later instance -- e.g. of a second ``fmpy.simulate_fmu``,
    which deletes the first unzip directory -- would otherwise resolve lazy submodule
    imports and package data (`dualcrane.core.motion.seaway.example_rao_path`) in a
    directory that no longer exists. All copies of one package name are byte-identical
    (the name is their hash), so the order is only about which copy still exists."""
    if not resources:
        return
    import sys

    resources = Path(resources).resolve()
    vendored = resources / _PACKAGE
    stamp = _read_stamp(resources)
    if stamp is None or stamp["package"] != _PACKAGE or not vendored.is_dir():
        return
    for name, module in list(sys.modules.items()):
        if not (name == _PACKAGE or name.startswith(_PACKAGE + ".")) or not hasattr(module, "__path__"):
            continue
        mine = str(vendored.joinpath(*name.split(".")[1:]))
        if not Path(mine).is_dir():
            continue
        module.__path__[:] = [mine] + [p for p in module.__path__ if p != mine and Path(p).is_dir()]
