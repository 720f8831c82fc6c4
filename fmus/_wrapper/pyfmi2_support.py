"""Python half of the pyfmi2 FMI 2.0 wrapper (see pyfmi2.c and ../README.md).

``dualcrane.fmu.build`` compiles this file's text into the wrapper binary; the C side
runs it once per process as the module ``_pyfmi2_support_<hash>`` (registered in
``sys.modules`` under that versioned name, so wrappers of different builds in one
process never share it). It must not import anything outside the standard library at
module level, and it must define no state that a second wrapper copy could not share.

The C side calls:

* :func:`instantiate` -- what pythonfmu 0.7.0 does at fmi2Instantiate: put the FMU's
  ``resources/`` on ``sys.path``, import the module named in ``resources/slavemodule.txt``
  (refusing an adapter or helper module of the same name that is already loaded with
  other contents), pick its ``Fmi2Slave`` subclass with the longest MRO and construct it
  with ``instance_name=, resources=, visible=``;
* :func:`finish` -- after every call: drain the slave's ``log_queue`` and turn a Python
  exception into one log message (type, text, where it was raised);
* :func:`serialize` / :func:`deserialize` -- the slave's ``_fmu_state_to_bytes`` /
  ``_fmu_state_from_bytes`` behind a small header naming the model class.
"""

import hashlib
import importlib
import inspect
import os
import re
import sys
import traceback
from urllib.parse import urlparse
from urllib.request import url2pathname

ENV_FILE = "python_env.txt"
MODULE_FILE = "slavemodule.txt"
STATE_MAGIC = b"pyfmi2-state\n"
FMI2_ERROR = 3


def resource_path(uri):
    """Local directory of an fmuResourceLocation (``file:///...`` URI, or a plain path)."""
    if not uri:
        raise ValueError("fmuResourceLocation is empty: the FMU needs its resources/ directory")
    if uri.startswith("file:"):
        parts = urlparse(uri)
        if parts.netloc not in ("", "localhost"):
            raise ValueError(f"fmuResourceLocation {uri!r}: only local file URIs are supported")
        path = url2pathname(parts.path)
    else:
        path = uri
    path = os.path.abspath(path)
    if not os.path.isdir(path):
        raise FileNotFoundError(f"fmuResourceLocation {uri!r}: directory {path!r} does not exist")
    return path


def read_env(resources):
    """``key=value`` lines of resources/python_env.txt (repeated keys -> list)."""
    env = {}
    try:
        with open(os.path.join(resources, ENV_FILE), encoding="utf-8") as f:
            for line in f:
                line = line.strip()
                if line and not line.startswith("#") and "=" in line:
                    key, value = line.split("=", 1)
                    env.setdefault(key.strip(), []).append(value.strip())
    except FileNotFoundError:
        pass
    return env


def embedded_setup(resources):
    """Only when the wrapper initialized Python itself (a C host): make the recorded
    site-packages of the build interpreter importable. Returns warnings."""
    import site

    warnings = []
    env = read_env(resources)
    want = env.get("python_version", [None])[0]
    have = "%d.%d.%d" % sys.version_info[:3]
    if want and want.rsplit(".", 1)[0] != have.rsplit(".", 1)[0]:
        warnings.append(f"FMU built with Python {want}, running on Python {have}")
    for d in env.get("site", []):
        if d in sys.path:
            continue
        if os.path.isdir(d):
            site.addsitedir(d)  # also runs its .pth files
        else:
            warnings.append(f"recorded site-packages directory {d!r} does not exist on this machine: "
                            "numpy/scipy must then come from PYTHONPATH or the Python installation")
    return warnings


def _check_guid(resources, guid):
    md = os.path.join(os.path.dirname(resources), "modelDescription.xml")
    if not guid or not os.path.isfile(md):
        return
    with open(md, "rb") as f:
        head = f.read(65536).decode("utf-8", "replace")
    m = re.search(r"<fmiModelDescription\b[^>]*?\bguid\s*=\s*([\"'])(.*?)\1", head, re.S)
    if m and m.group(2) != guid:
        raise ValueError(f"fmuGUID {guid!r} does not match the guid {m.group(2)!r} of {md}")


def model_class(module):
    """The non-abstract ``Fmi2Slave`` subclass of ``module`` with the longest MRO (as
    pythonfmu's builder picks it); matched by the base's name so that the vendored and
    an installed pythonfmu copy both count."""
    found = {}
    for _, obj in inspect.getmembers(module, inspect.isclass):
        mro = inspect.getmro(obj)
        if any(b.__name__ == "Fmi2Slave" for b in mro) and not inspect.isabstract(obj):
            found[obj] = len(mro)
    if not found:
        raise TypeError(f"module {module.__name__!r} defines no (non-abstract) Fmi2Slave subclass")
    longest = max(found.values())
    classes = [c for c, n in found.items() if n == longest]
    if len(classes) > 1:
        raise TypeError(f"module {module.__name__!r}: several Fmi2Slave subclasses qualify: "
                        f"{sorted(c.__name__ for c in classes)}")
    return classes[0]


def _sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


MODULE_TAG = "__pyfmi2_sha256__"


def _own_modules(resources):
    """{module name: sha256} of the ``*.py`` files directly in ``resources/``: the adapter
    and its helper modules, which are imported by module name."""
    out = {}
    for entry in sorted(os.listdir(resources)):
        stem, ext = os.path.splitext(entry)
        path = os.path.join(resources, entry)
        if ext == ".py" and stem.isidentifier() and os.path.isfile(path):
            out[stem] = _sha256(path)
    return out


def _loaded_digest(module):
    """sha256 of a loaded module's source: recorded by an earlier instantiation, else read
    from its file (None if there is none any more)."""
    known = module.__dict__.get(MODULE_TAG)
    if known is None:
        path = getattr(module, "__file__", None)
        if path and path.endswith(".py") and os.path.isfile(path):
            known = _sha256(path)
    return known


def _import_adapter(resources, name):
    """Import the adapter module by name. All FMUs share one ``sys.modules``, so the adapter
    and every helper module of this FMU must be the module of that name already loaded, if
    any: a different one (another FMU's, another build's, the host's) is refused, since the
    FMU would run code it does not ship."""
    mine = _own_modules(resources)
    for mod, digest in mine.items():
        module = sys.modules.get(mod)
        known = None if module is None else _loaded_digest(module)
        if known is not None and known != digest:
            raise ImportError(
                f"a different module {mod!r} is already loaded in this process (from "
                f"{getattr(module, '__file__', '?')}), not this FMU's {os.path.join(resources, mod + '.py')}; "
                "FMUs whose adapter or helper modules share a name must be built from the same sources "
                "(`dualcrane build-fmus`), or the modules renamed, to be used in one process")
    module = importlib.import_module(name)
    for mod in mine:  # record what was loaded, for the next FMU (its file may be deleted by then)
        loaded = sys.modules.get(mod)
        if loaded is not None and MODULE_TAG not in loaded.__dict__:
            digest = _loaded_digest(loaded)
            if digest is not None:
                loaded.__dict__[MODULE_TAG] = digest
    return module


def instantiate(instance_name, resource_uri, guid, visible):
    """-> (slave, class, constructor kwargs, warnings). On failure the warnings (e.g. a
    missing recorded site-packages directory) are attached to the exception as notes."""
    warnings = []
    try:
        resources = resource_path(resource_uri)
        if getattr(sys, "_pyfmi2_embedded", False):
            warnings += embedded_setup(resources)
        _check_guid(resources, guid)
        if resources not in sys.path:
            sys.path.insert(0, resources)
        with open(os.path.join(resources, MODULE_FILE), encoding="utf-8") as f:
            name = f.read().strip()
        cls = model_class(_import_adapter(resources, name))
        kwargs = {"instance_name": instance_name, "resources": resources, "visible": bool(visible)}
        return cls(**kwargs), cls, kwargs, warnings
    except BaseException as exc:
        for w in warnings:
            exc.add_note(w)
        raise


def printf_safe(text):
    """FMI loggers treat the message as a printf format. A message whose '%' all come as
    '%%' (what dualcrane.fmu.runtime writes) is passed as is; any other '%' -> all doubled."""
    text = str(text)
    return text if "%" not in text.replace("%%", "") else text.replace("%", "%%")


def _where(exc):
    frames = traceback.extract_tb(exc.__traceback__) if exc.__traceback__ else []
    if not frames:
        return ""
    f = frames[-1]
    return f" [{os.path.basename(f.filename)}:{f.lineno} in {f.name}]"


def finish(slave, function, exc, exc_status=FMI2_ERROR):
    """Log messages of one FMI call: the slave's queued messages (drained), then the
    exception ``exc`` (if any) as "<function>: <Type>: <text> [file:line in func]" -- left
    out when the slave already logged exactly that text with status >= fmi2Error (what
    ``fmuvars.fail`` does before it raises). -> list of (status, category, message)."""
    out = []
    queue = getattr(slave, "log_queue", None) if slave is not None else None
    if queue:
        items = list(queue)
        del queue[:]
        for m in items:
            status = int(getattr(m, "status", 0))
            category = getattr(m, "category", None) or "logAll"
            out.append((status, str(category), printf_safe(getattr(m, "msg", m))))
    if exc is not None:
        text = str(exc)
        logged = any(s >= FMI2_ERROR and m.replace("%%", "%") == text for s, _, m in out)
        if not logged:
            name = "logStatusFatal" if exc_status >= 4 else "logStatusError"
            notes = "".join(f"; {n}" for n in getattr(exc, "__notes__", ()))
            out.append((exc_status, name,
                        printf_safe(f"{function}: {type(exc).__name__}: {text}{_where(exc)}{notes}")))
    return out


def serialize(slave, state):
    data = slave._fmu_state_to_bytes(state)
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"_fmu_state_to_bytes returned {type(data).__name__}, not bytes")
    return STATE_MAGIC + type(slave).__qualname__.encode() + b"\n" + bytes(data)


def deserialize(slave, data):
    data = bytes(data)
    head = STATE_MAGIC + type(slave).__qualname__.encode() + b"\n"
    if not data.startswith(head):
        origin = data[len(STATE_MAGIC):].split(b"\n", 1)[0] if data.startswith(STATE_MAGIC) else None
        raise ValueError("serialized FMU state was not produced by this FMU "
                         + (f"(it belongs to {origin.decode(errors='replace')!r}, this is "
                            f"{type(slave).__qualname__!r})" if origin is not None else "(no pyfmi2 header)"))
    return slave._fmu_state_from_bytes(data[len(head):])


def known_category(slave, category):
    return category in getattr(slave, "log_categories", {})
