"""Array namespaces: the one step's arithmetic over numpy (the C engine's backend) or torch on a device (the
MuJoCo Warp backend, `ultra_spine_env.warp`).

`ultra_spine_env.core.SpineStep`, the tasks and their reward terms write the batch's arithmetic against a
namespace `xp` with numpy's names (`xp.sum(x, axis)`, `xp.maximum`, `xp.where`, ...): `NUMPY` is numpy itself
(its fastest forms: `np.add.reduce` for a sum, ndarray's own `copy`), so the numpy path runs the calls it ran
before, bit for bit; `TorchNamespace(device)` maps the same names onto torch, so the same code runs on the
device's tensors. Only the names the step uses are here (the array API standard's, as `array_api_compat`
would give, without the dependency). Torch is imported only by `TorchNamespace`.

A reward term or observation entry of one's own that should run on both backends uses `q.xp`
(`StepQuantities.xp`) where it would use numpy.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np


def _np_asarray(x: Any, dtype: Any = None) -> np.ndarray:
    return np.asarray(x, dtype=dtype)


def _np_astype(x: np.ndarray, dtype: Any) -> np.ndarray:
    return x.astype(dtype)


def _np_array(x: Any, dtype: Any = None) -> np.ndarray:
    return np.array(x, dtype=dtype)


def _np_to_numpy(x: Any) -> np.ndarray:
    return np.asarray(x)


def _np_minimum_into(x: np.ndarray, bound: Any, out: np.ndarray) -> np.ndarray:
    return np.minimum(x, bound, out=out)


def _np_any(x: Any) -> bool:
    return np.count_nonzero(x) != 0  # numpy's quickest "any" on small arrays


#: numpy, under the namespace's names (`is_numpy` tells the backends apart).
NUMPY = SimpleNamespace(
    name="numpy",
    is_numpy=True,
    device=None,
    float32=np.float32,
    float64=np.float64,
    int64=np.int64,
    bool=np.bool_,
    sum=np.add.reduce,  # (x, axis): numpy's sum without its Python wrapper
    amax=np.maximum.reduce,  # (x, axis)
    maximum=np.maximum,
    minimum=np.minimum,
    minimum_into=_np_minimum_into,  # (x, bound, out)
    abs=np.abs,
    sqrt=np.sqrt,
    sin=np.sin,
    arccos=np.arccos,
    arctan2=np.arctan2,
    copysign=np.copysign,
    exp=np.exp,
    tanh=np.tanh,
    clip=np.clip,
    where=np.where,
    concatenate=np.concatenate,
    stack=np.stack,
    swapaxes=np.swapaxes,
    reshape=np.reshape,
    arange=np.arange,
    zeros=np.zeros,
    empty=np.empty,
    ones=np.ones,
    full=np.full,
    asarray=_np_asarray,  # no copy where none is needed
    array=_np_array,  # always a copy
    astype=_np_astype,
    copy=np.ndarray.copy,
    any=_np_any,
    nonzero=np.nonzero,
    to_numpy=_np_to_numpy,
)


class TorchNamespace:
    """numpy's names (those of `NUMPY`) over torch tensors on `device` ("cpu", "cuda", "cuda:1", ...).

    Host arrays given to `asarray`/`array` are copied to the device; `to_numpy` copies back (a sync)."""

    is_numpy = False
    name = "torch"

    def __init__(self, device: str = "cpu"):
        import torch

        self.torch = t = torch
        self.device = t.device(device)
        self.float32, self.float64, self.int64, self.bool = t.float32, t.float64, t.int64, t.bool
        self.abs, self.sqrt, self.sin, self.arccos, self.arctan2 = t.abs, t.sqrt, t.sin, t.arccos, t.atan2
        self.copysign = t.copysign
        self.exp, self.tanh, self.swapaxes, self.reshape = t.exp, t.tanh, t.swapaxes, t.reshape

    def _dtype(self, dtype: Any) -> Any:
        """A numpy or torch dtype (or float, bool, int) as torch's."""
        if dtype is None or not isinstance(dtype, (type, np.dtype)):
            return dtype
        t = self.torch
        kind = np.dtype(dtype)
        return {
            np.dtype(np.float64): t.float64,
            np.dtype(np.float32): t.float32,
            np.dtype(np.bool_): t.bool,
            np.dtype(np.int64): t.int64,
            np.dtype(np.int32): t.int32,
        }[kind]

    def sum(self, x, axis):
        return self.torch.sum(x, dim=axis)

    def amax(self, x, axis):
        return self.torch.amax(x, dim=axis)

    def maximum(self, a, b):
        t = self.torch
        if not isinstance(b, t.Tensor):
            return t.clamp(a, min=b)
        if not isinstance(a, t.Tensor):
            return t.clamp(b, min=a)
        return t.maximum(a, b)

    def minimum(self, a, b):
        t = self.torch
        if not isinstance(b, t.Tensor):
            return t.clamp(a, max=b)
        if not isinstance(a, t.Tensor):
            return t.clamp(b, max=a)
        return t.minimum(a, b)

    def minimum_into(self, x, bound, out):
        return self.torch.clamp(x, max=bound, out=out)

    def clip(self, x, lo, hi):
        return self.torch.clamp(x, lo, hi)

    def where(self, cond, a, b):
        t = self.torch
        if not isinstance(a, t.Tensor):
            a = t.as_tensor(a, dtype=b.dtype if isinstance(b, t.Tensor) else None, device=self.device)
        if not isinstance(b, t.Tensor):
            b = t.as_tensor(b, dtype=a.dtype, device=self.device)
        return t.where(cond, a, b)

    def concatenate(self, arrays, axis=0):
        return self.torch.cat(list(arrays), dim=axis)

    def stack(self, arrays, axis=0):
        return self.torch.stack(list(arrays), dim=axis)

    def arange(self, n):
        return self.torch.arange(n, device=self.device)

    def zeros(self, shape, dtype=np.float64):
        return self.torch.zeros(shape, dtype=self._dtype(dtype), device=self.device)

    def empty(self, shape, dtype=np.float64):
        return self.torch.empty(shape, dtype=self._dtype(dtype), device=self.device)

    def ones(self, shape, dtype=np.float64):
        return self.torch.ones(shape, dtype=self._dtype(dtype), device=self.device)

    def full(self, shape, value, dtype=None):
        t = self.torch
        shape = tuple(shape) if isinstance(shape, (tuple, list)) else (shape,)
        if isinstance(value, t.Tensor):
            return value.to(self._dtype(dtype) or value.dtype).expand(shape).clone()
        if dtype is None:
            dtype = np.bool_ if isinstance(value, (bool, np.bool_)) else np.float64
        return t.full(shape, value, dtype=self._dtype(dtype), device=self.device)

    def asarray(self, x, dtype=None):
        t = self.torch
        if dtype is None and not isinstance(x, (t.Tensor, np.ndarray)):
            x = np.asarray(x)  # numpy's dtypes (float64 for Python floats)
        return t.as_tensor(x, dtype=self._dtype(dtype), device=self.device)

    def array(self, x, dtype=None):
        t = self.torch
        if isinstance(x, t.Tensor):
            return x.to(dtype=self._dtype(dtype) or x.dtype, copy=True)
        return self.asarray(np.array(x), dtype).clone()

    def astype(self, x, dtype):
        return x.to(self._dtype(dtype))

    def copy(self, x):
        return x.clone()

    def any(self, x) -> bool:
        return bool(x.any()) if isinstance(x, self.torch.Tensor) else bool(np.any(x))

    def nonzero(self, x):
        return self.torch.nonzero(x, as_tuple=True)

    def to_numpy(self, x) -> np.ndarray:
        if isinstance(x, self.torch.Tensor):
            return x.detach().cpu().numpy()
        return np.asarray(x)


def namespace(backend: str = "numpy", device: str | None = None) -> Any:
    """The namespace of `backend`: `NUMPY`, or a `TorchNamespace` on `device` (default "cpu")."""
    if backend == "numpy":
        return NUMPY
    if backend == "torch":
        return TorchNamespace(device or "cpu")
    raise ValueError(f"array backend must be 'numpy' or 'torch', got {backend!r}")
