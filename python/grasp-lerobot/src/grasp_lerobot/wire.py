"""The openpi policy-server wire: msgpack with numpy arrays in msgpack-numpy form.

Byte-compatible with openpi_client.msgpack_numpy: an array is a map with bin keys
``__ndarray__``, ``data`` (raw C-order bytes), ``dtype`` (``<f4``...), ``shape``;
a numpy scalar is ``__npgeneric__``, ``data``, ``dtype``. Object, void and complex
dtypes are refused, and nothing is ever unpickled.
"""

import functools

import msgpack
import numpy as np

_REFUSED = ("V", "O", "c")


def _pack(obj):
    if isinstance(obj, (np.ndarray, np.generic)) and obj.dtype.kind in _REFUSED:
        raise ValueError(f"unsupported dtype {obj.dtype}")
    if isinstance(obj, np.ndarray):
        obj = np.ascontiguousarray(obj)
        return {b"__ndarray__": True, b"data": obj.tobytes(), b"dtype": obj.dtype.str, b"shape": list(obj.shape)}
    if isinstance(obj, np.generic):
        return {b"__npgeneric__": True, b"data": obj.item(), b"dtype": obj.dtype.str}
    return obj


def _unpack(obj):
    if b"__ndarray__" in obj:
        dtype = np.dtype(obj[b"dtype"])
        if dtype.kind in _REFUSED:
            raise ValueError(f"unsupported dtype {dtype}")
        return np.ndarray(buffer=obj[b"data"], dtype=dtype, shape=tuple(obj[b"shape"]))
    if b"__npgeneric__" in obj:
        dtype = np.dtype(obj[b"dtype"])
        if dtype.kind in _REFUSED:
            raise ValueError(f"unsupported dtype {dtype}")
        return dtype.type(obj[b"data"])
    return obj


packb = functools.partial(msgpack.packb, default=_pack)
unpackb = functools.partial(msgpack.unpackb, object_hook=_unpack)


def api_key_ok(headers, key):
    """Whether the request headers carry ``key`` (as the bank accepts it)."""
    if key is None:
        return True
    auth = headers.get("Authorization", "") or ""
    for scheme in ("Api-Key ", "Bearer "):
        if auth.startswith(scheme) and auth[len(scheme):].strip() == key:
            return True
    return (headers.get("x-api-key", "") or "").strip() == key
