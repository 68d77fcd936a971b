"""Encode stage outputs into store parts and back — without pickle, ever.

A stage's value is a DataFrame, a numeric ndarray, or a dict of: numeric/bool arrays (one
``.npz``), DataFrames (Parquet each), ``bytes`` (PNG / SVG / MCAP by magic), fitted estimators
(skops, loaded only with an explicit list of trusted type prefixes) and JSON-able values (one
``.json``).
"""
from __future__ import annotations

import io
import json
import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from motorlab.pipeline.core import bounded

MAGIC = {
    "npz": b"PK\x03\x04",
    "npy": b"\x93NUMPY",
    "parquet": b"PAR1",
    "png": b"\x89PNG\r\n\x1a\n",
    "mcap": b"\x89MCAP0\r\n",
    "skops": b"PK\x03\x04",
}
#: Type prefixes skops may rebuild. Nothing else is ever constructed from the store.
TRUSTED_PREFIXES = ("sklearn.", "numpy.", "scipy.", "motorlab.learners.", "collections.")
#: The only ``builtins`` skops may rebuild (``builtins.eval`` & co. would run code).
TRUSTED_BUILTINS = {f"builtins.{t}" for t in ("dict", "list", "tuple", "set", "frozenset", "int",
                                              "float", "complex", "str", "bytes", "bytearray",
                                              "bool", "slice", "range", "NoneType")}
#: Classes under trusted prefixes that touch files or run code when constructed.
DENIED_TYPES = ("numpy.memmap", "numpy.lib", "numpy.load", "numpy.save", "numpy.testing",
                "numpy.distutils", "numpy.f2py", "scipy.io", "scipy.weave", "sklearn.externals",
                "sklearn.utils._joblib", "sklearn.datasets", "sklearn.utils._testing",
                "collections.abc", "numpy.ctypeslib")
#: module name parts that are never imported to look a type up (``scipy.conftest``
#: ran pytest configuration code before it was refused)
_UNSAFE_PART = re.compile(r"^_*(conftest|tests?|testing|testutils?|test_\w*|\w*_tests?|setup|main|"
                          r"benchmarks?|pytest\w*|distutils|f2py|conftest\w*)\Z")


class FormatError(ValueError):
    """A part does not have the format its manifest claims, or is unsafe to load."""


class NonFiniteOutput(ValueError):
    """A stage returned NaN/Inf where finite numbers are declared."""


@dataclass
class Part:
    name: str
    format: str
    data: bytes


def _is_estimator(v: Any) -> bool:
    return hasattr(v, "fit") and hasattr(v, "get_params")


def _check_array(name: str, a: np.ndarray, allow_nonfinite: bool) -> np.ndarray:
    if a.dtype == object or a.dtype.kind not in "biufcUSM":
        raise TypeError(f"output {name!r}: arrays must be numeric, bool or string, not {a.dtype}")
    if not allow_nonfinite and a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
        bad = int(np.size(a) - np.count_nonzero(np.isfinite(a)))
        raise NonFiniteOutput(f"output {name!r} has {bad} NaN/Inf values")
    return a


def _check_json(name: str, v: Any, allow_nonfinite: bool) -> None:
    if isinstance(v, float) and not math.isfinite(v) and not allow_nonfinite:
        raise NonFiniteOutput(f"output {name!r} is {v}")
    if isinstance(v, dict):
        for k, x in v.items():
            _check_json(f"{name}.{k}", x, allow_nonfinite)
    elif isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            _check_json(f"{name}[{i}]", x, allow_nonfinite)


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def _df_part(name: str, df, allow_nonfinite: bool) -> Part:
    import pandas as pd

    if not allow_nonfinite:
        num = df.select_dtypes(include=[np.floating])
        if num.size and not np.all(np.isfinite(num.to_numpy())):
            raise NonFiniteOutput(f"output {name!r} (table) has NaN/Inf values")
    for c in df.columns:
        if df[c].dtype == object and not all(isinstance(x, (str, type(None))) for x in df[c]):
            raise TypeError(f"output {name!r}: column {c!r} holds objects; tables take numbers/strings")
    buf = io.BytesIO()
    pd.DataFrame(df).to_parquet(buf, index=False)
    return Part(name, "parquet", buf.getvalue())


def _bytes_format(name: str, b: bytes) -> str:
    for fmt in ("png", "mcap"):
        if b.startswith(MAGIC[fmt]):
            return fmt
    head = b[:256].lstrip()
    if head.startswith(b"<svg") or (head.startswith(b"<?xml") and b"<svg" in b[:1024]):
        return "svg"
    raise TypeError(f"output {name!r}: bytes must be PNG, SVG or MCAP")


BIG_ARRAY = 1 << 20


def _npy_part(name: str, a: np.ndarray) -> Part:
    a = np.ascontiguousarray(a)
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, np.lib.format.header_data_from_array_1_0(a))
    return Part(name, "npy", b"".join((hdr.getvalue(), a.data)))


def encode(value: Any, *, allow_nonfinite: bool = False) -> tuple[str, list[Part]]:
    """Split a stage value into parts. Returns (kind, parts)."""
    import pandas as pd

    if isinstance(value, pd.DataFrame):
        return "dataframe", [_df_part("table", value, allow_nonfinite)]
    if isinstance(value, np.ndarray):
        return "ndarray", [_npy_part("data", _check_array("data", value, allow_nonfinite))]
    if not isinstance(value, dict):
        raise TypeError(f"a stage must return a DataFrame, an ndarray or a dict, not {type(value).__name__}")
    arrays: dict[str, np.ndarray] = {}
    plain: dict[str, Any] = {}
    parts: list[Part] = []
    for k, v in value.items():
        if not isinstance(k, str) or not k.isidentifier():
            raise TypeError(f"output names must be identifiers, got {k!r}")
        if isinstance(v, np.ndarray):
            arrays[k] = _check_array(k, v, allow_nonfinite)
        elif isinstance(v, pd.DataFrame):
            parts.append(_df_part(k, v, allow_nonfinite))
        elif isinstance(v, (bytes, bytearray)):
            parts.append(Part(k, _bytes_format(k, bytes(v)), bytes(v)))
        elif _is_estimator(v):
            import skops.io as sio

            parts.append(Part(k, "skops", sio.dumps(v)))
        else:
            v = _jsonable(v)
            _check_json(k, v, allow_nonfinite)
            plain[k] = v
    small = {}
    for k, a in arrays.items():   # large arrays get a .npy of their own: no zip CRC, one copy less
        if a.nbytes >= BIG_ARRAY and k not in ("arrays", "values"):
            parts.append(_npy_part(k, a))
        else:
            small[k] = a
    if small:
        buf = io.BytesIO()
        np.savez(buf, **small)  # type: ignore[arg-type]  # numpy's stub types the keywords as allow_pickle
        parts.append(Part("arrays", "npz", buf.getvalue()))
    if plain:
        try:
            data = json.dumps(plain, sort_keys=True, allow_nan=allow_nonfinite).encode()
        except (TypeError, ValueError) as e:
            raise TypeError(f"stage output is not JSON-serialisable: {e}") from None
        parts.append(Part("values", "json", data))
    return "dict", parts


def check_magic(fmt: str, head: bytes) -> bool:
    if fmt == "json":
        return head[:1] in (b"{", b"[")
    if fmt == "svg":
        return head.lstrip()[:1] == b"<"
    m = MAGIC.get(fmt)
    return m is not None and head.startswith(m)


def _trusted_type(name: str) -> bool:
    """A type skops may construct: a class (never a function: skops calls what it rebuilds)
    under a trusted prefix, not on the deny list; only plain data types from builtins."""
    if name in TRUSTED_BUILTINS:
        return True
    if not name.startswith(TRUSTED_PREFIXES) or any(name == d or name.startswith(d + ".") for d in DENIED_TYPES):
        return False
    mod, _, attr = name.rpartition(".")
    if not mod or not attr.isidentifier() or any(not p.isidentifier() for p in mod.split(".")):
        return False
    if any(_UNSAFE_PART.match(p) for p in mod.split(".")):
        return False          # refused by name: a test or build module is never imported
    import importlib

    try:
        obj = getattr(importlib.import_module(mod), attr)
    except Exception:
        return False
    return isinstance(obj, type)


def _load_skops(data: bytes) -> Any:
    import skops.io as sio

    untrusted = sio.get_untrusted_types(data=data)
    bad = [t for t in untrusted if not _trusted_type(t)]
    if bad:
        raise FormatError(f"stored model names untrusted types {bad}; refusing to load")
    return sio.loads(data, trusted=untrusted)


def _read_npy(data) -> np.ndarray:
    """An ``.npy`` part as an array: the header parsed by numpy, the data taken in place from
    the read buffer (``np.frombuffer``; a writable bytearray buffer becomes the array's memory,
    immutable bytes are copied) instead of numpy's chunked file read. Same checks as
    ``read_array(…, allow_pickle=False)``: no object dtypes, exact length."""
    fmt = np.lib.format
    head = io.BytesIO(memoryview(data)[:65536 + 16])
    version = fmt.read_magic(head)
    if version == (1, 0):
        shape, fortran, dtype = fmt.read_array_header_1_0(head)
    elif version in ((2, 0), (3, 0)):
        shape, fortran, dtype = fmt.read_array_header_2_0(head)
    else:
        raise FormatError(f"unsupported .npy version {version}")
    if dtype.hasobject:
        raise FormatError("object arrays cannot be loaded (allow_pickle=False)")
    offset = head.tell()
    count = math.prod(shape)
    if len(data) - offset != count * dtype.itemsize:
        raise FormatError(f".npy part holds {len(data) - offset} data bytes, its header says "
                          f"{count * dtype.itemsize}")
    arr = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
    if not arr.flags.writeable:
        arr = arr.copy()
    return arr.reshape(shape[::-1]).transpose() if fortran else arr.reshape(shape)


def decode_part(fmt: str, data: bytes) -> Any:
    try:
        if fmt == "npz":
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
        if fmt == "npy":
            return _read_npy(data)
        if fmt == "parquet":
            import pandas as pd

            return pd.read_parquet(io.BytesIO(data))
        if fmt == "json":
            return bounded.loads_json(data, max_depth=500)
        if fmt in ("png", "svg", "mcap"):
            return bytes(data)
        if fmt == "skops":
            return _load_skops(bytes(data))
    except FormatError:
        raise
    except Exception as e:  # corrupt bytes, object arrays (allow_pickle=False), bad zip …
        raise FormatError(f"cannot decode {fmt} part: {type(e).__name__}: {e}") from None
    raise FormatError(f"unknown format {fmt!r}")


def decode(kind: str, parts: list[tuple[str, str, bytes]]) -> Any:
    """Inverse of :func:`encode` from (name, format, bytes) triples."""
    if kind == "dataframe":
        return decode_part(parts[0][1], parts[0][2])
    if kind == "ndarray":
        _, fmt, data = parts[0]
        return decode_part(fmt, data) if fmt == "npy" else decode_part("npz", data)["data"]
    out: dict[str, Any] = {}
    for name, fmt, data in parts:
        v = decode_part(fmt, data)
        if name == "arrays" and fmt == "npz":
            out.update(v)
        elif name == "values" and fmt == "json":
            out.update(v)
        else:
            out[name] = v
    return out
