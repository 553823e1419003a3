"""Read a PyTorch zip checkpoint (torch.save) into NumPy without torch and without running code.

A checkpoint is a zip of `data.pkl` (the pickled objects) and one file per tensor storage.
The unpickler below never imports a class: every class becomes an inert `Module` record of
its name, attributes, parameters and children, and tensors become NumPy arrays. So a
checkpoint can be read where torch is not installed, and a hostile one cannot execute code.
"""

from __future__ import annotations

import collections
import pickle
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from comanip.errors import ComanipError

_STORAGE_DTYPES: dict[str, type[np.generic]] = {
    "HalfStorage": np.float16,
    "FloatStorage": np.float32,
    "DoubleStorage": np.float64,
    "LongStorage": np.int64,
    "IntStorage": np.int32,
    "ShortStorage": np.int16,
    "CharStorage": np.int8,
    "ByteStorage": np.uint8,
    "BoolStorage": np.bool_,
}


class CheckpointError(ComanipError, ValueError):
    """A checkpoint file cannot be read or does not hold what was expected."""


@dataclass
class Module:
    """An inert record of one pickled torch/ultralytics module."""

    kind: str  # class name, e.g. "Conv2d", "C3k2"
    attrs: dict[str, Any] = field(default_factory=dict)
    params: dict[str, NDArray[Any]] = field(default_factory=dict)  # parameters and buffers
    children: dict[str, Module] = field(default_factory=dict)

    def __getitem__(self, name: str | int) -> Module:
        """The child module `name` (ModuleList / Sequential children are "0", "1", ...)."""
        try:
            return self.children[str(name)]
        except KeyError:
            raise CheckpointError(
                f"{self.kind} has no child {name!r}; children: {list(self.children)}") from None


class _Stub:
    """Stands in for any pickled class; keeps its state, runs nothing."""

    qualname = "?"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.state: Any = None

    def __setstate__(self, state: Any) -> None:
        self.state = state


def _rebuild_tensor(storage: NDArray[Any], offset: int, size: tuple[int, ...],
                    stride: tuple[int, ...], *_: Any) -> NDArray[Any]:
    if len(size) == 0:
        return storage[offset:offset + 1].reshape(()).copy()
    strides = [s * storage.itemsize for s in stride]
    return np.lib.stride_tricks.as_strided(storage[offset:], shape=size, strides=strides).copy()


def _rebuild_parameter(data: NDArray[Any], *_: Any) -> NDArray[Any]:
    return data


class _Unpickler(pickle.Unpickler):
    def __init__(self, file: Any, archive: zipfile.ZipFile, prefix: str) -> None:
        super().__init__(file)
        self._archive, self._prefix = archive, prefix
        self._stubs: dict[tuple[str, str], type[_Stub]] = {}

    def find_class(self, module: str, name: str) -> Any:
        if module == "torch._utils" and name == "_rebuild_tensor_v2":
            return _rebuild_tensor
        if module == "torch._utils" and name == "_rebuild_parameter":
            return _rebuild_parameter
        if module == "collections" and name == "OrderedDict":
            return collections.OrderedDict
        if module == "torch" and name in _STORAGE_DTYPES:
            return name
        if module == "torch" and name == "Size":
            return tuple
        if module in ("builtins", "__builtin__") and name in ("set", "frozenset", "slice"):
            return {"set": set, "frozenset": frozenset, "slice": slice}[name]
        key = (module, name)
        if key not in self._stubs:
            self._stubs[key] = type(name, (_Stub,), {"qualname": f"{module}.{name}"})
        return self._stubs[key]

    def persistent_load(self, pid: Any) -> NDArray[Any]:
        kind, storage_type, key, _location, _numel = pid
        if kind != "storage" or storage_type not in _STORAGE_DTYPES:
            raise CheckpointError(f"unsupported tensor storage {pid!r}")
        raw = self._archive.read(f"{self._prefix}data/{key}")
        return np.frombuffer(raw, dtype=np.dtype(_STORAGE_DTYPES[storage_type]).newbyteorder("<"))


def _to_module(obj: Any) -> Module:
    state = obj.state if isinstance(obj, _Stub) else None
    if not isinstance(state, dict):
        raise CheckpointError(f"expected a pickled nn.Module, got {type(obj).__name__}")
    params = {k: np.asarray(v) for group in ("_parameters", "_buffers")
              for k, v in (state.get(group) or {}).items() if v is not None}
    children = {k: _to_module(v) for k, v in (state.get("_modules") or {}).items()
                if v is not None}
    attrs = {k: v for k, v in state.items() if not k.startswith("_")}
    return Module(type(obj).__name__, attrs, params, children)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """The checkpoint's top-level dict; nn.Module values become `Module` records."""
    p = Path(path)
    try:
        archive = zipfile.ZipFile(p)
    except (OSError, zipfile.BadZipFile) as exc:
        raise CheckpointError(f"{p} is not a PyTorch zip checkpoint: {exc}") from exc
    with archive:
        pkl = [n for n in archive.namelist() if n.endswith("/data.pkl") or n == "data.pkl"]
        if not pkl:
            raise CheckpointError(f"{p} has no data.pkl: not a torch.save checkpoint")
        prefix = pkl[0][: -len("data.pkl")]
        with archive.open(pkl[0]) as f:
            top = _Unpickler(f, archive, prefix).load()
    if not isinstance(top, dict):
        raise CheckpointError(f"{p} holds a {type(top).__name__}, expected a dict checkpoint")
    return {k: _to_module(v) if isinstance(v, _Stub) and isinstance(v.state, dict)
            and "_modules" in v.state else v for k, v in top.items()}
