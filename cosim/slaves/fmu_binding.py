"""fmpy's FMU classes with the FMI functions bound on first call instead of all at load.

fmpy (0.3.2x) gives each instance its C functions' prototypes in ``_FMU._loadFunctions``: it
walks every ``fmi2*``/``fmi3*`` method of the instance (``inspect.getmembers``) and reads
each method's signature (``inspect.signature``; 34 for FMI 2.0, 75 for FMI 3.0) to set
``argtypes`` and ``restype`` on the shared library's function, about 1 ms per instance,
while a run calls a dozen of them. Here the prototype of each method is read once per class and process
(:func:`_prototype`) and set on the library's function when ``_call`` first asks for it (the
instance's ``_functions`` dict fills itself). The calls, their types and their checks are
fmpy's own; only when they are bound changes.

``lazy_class(cls)`` returns the lazily binding subclass of an fmpy class, or ``cls`` itself
if this fmpy does not bind through ``_loadFunctions`` and ``_call`` (another version).
"""
from __future__ import annotations

import inspect
import types
import typing
from ctypes import c_char_p, c_int

_PROTOTYPES: dict[tuple[type, str], tuple[list, list, object]] = {}
_CLASSES: dict[type, type] = {}


def _prototype(cls: type, name: str) -> tuple[list, list, object]:
    """(argument names, argtypes, restype) of fmpy's method ``name`` of ``cls``, as fmpy's
    ``_loadFunctions`` derives them from its annotations; read once per class.

    A plain function's parameters and annotations are read from the function itself
    (``__code__``, ``__annotations__``: about 10 us) instead of ``inspect.signature``
    (about 40 us, six to a dozen of them in every run's first FMU); anything else (a wrapped
    function, annotations kept as text, keyword-only or variable arguments) goes through
    :func:`_signature_prototype`, which gives the same for a plain function (tested on every
    FMI method of fmpy's classes)."""
    key = (cls, name)
    found = _PROTOTYPES.get(key)
    if found is None:
        found = _PROTOTYPES[key] = _plain_prototype(getattr(cls, name)) or \
            _signature_prototype(getattr(cls, name))
    return found


def _plain_prototype(fn) -> tuple[list, list, object] | None:
    """The prototype of a plain function from its code object and annotations, or None where
    that is not what ``inspect.signature`` would read."""
    code = getattr(fn, "__code__", None)
    annotations = getattr(fn, "__annotations__", None)
    if code is None or not isinstance(annotations, dict) or hasattr(fn, "__wrapped__") \
            or code.co_kwonlyargcount or code.co_flags & (inspect.CO_VARARGS
                                                         | inspect.CO_VARKEYWORDS):
        return None
    names = list(code.co_varnames[1:code.co_argcount])    # without self
    if any(isinstance(a, str) for a in annotations.values()):
        return None
    argtypes = [_argtype(annotations.get(n, inspect.Parameter.empty)) for n in names]
    return names, argtypes, _restype(annotations.get("return", inspect.Signature.empty))


def _signature_prototype(fn) -> tuple[list, list, object]:
    """The prototype as fmpy's ``_loadFunctions`` reads it, through ``inspect.signature``."""
    sig = inspect.signature(fn)
    params = list(sig.parameters.values())[1:]    # without self
    return ([p.name for p in params], [_argtype(p.annotation) for p in params],
            _restype(sig.return_annotation))


def _argtype(annotation):
    return typing.get_args(annotation)[0] if isinstance(annotation, types.UnionType) \
        else annotation


def _restype(annotation):
    return c_char_p if annotation is bytes else c_int if annotation is int else annotation


class _Functions(dict):
    """An instance's ``_functions``: the library's function of an FMI name, its prototype set
    when first asked for."""

    def __init__(self, fmu):
        super().__init__()
        self._dll, self._cls = fmu.dll, type(fmu)

    def __missing__(self, name: str):
        argnames, argtypes, restype = _prototype(self._cls, name)
        c_fun = getattr(self._dll, name)
        c_fun.argnames, c_fun.argtypes, c_fun.restype = argnames, argtypes, restype
        self[name] = c_fun
        return c_fun


def _load_on_call(self) -> None:
    self._functions = _Functions(self)


def lazy_class(cls: type) -> type:
    """The subclass of the fmpy class ``cls`` (``FMU2Slave``, ``FMU3Slave``) that binds each
    FMI function on its first call (module docstring), or ``cls`` if this fmpy binds
    otherwise."""
    if cls in _CLASSES:
        return _CLASSES[cls]
    lazy = cls
    if callable(getattr(cls, "_loadFunctions", None)) and callable(getattr(cls, "_call", None)):
        # Same name: fmpy's FMI 1.0 logic and messages read the class name.
        lazy = type(cls.__name__, (cls,), {"_loadFunctions": _load_on_call,
                                           "__module__": __name__})
    _CLASSES[cls] = lazy
    return lazy
