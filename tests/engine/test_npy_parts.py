"""The store's .npy part reader: numpy's header, the data taken in place, numpy's checks."""
import io

import numpy as np
import pytest

from motorlab.pipeline.store.serialize import FormatError, decode_part


def _npy(a) -> bytes:
    b = io.BytesIO()
    np.save(b, a, allow_pickle=True)
    return b.getvalue()


@pytest.mark.parametrize("a", [
    np.arange(12.0).reshape(3, 4),
    np.asfortranarray(np.arange(24.0).reshape(2, 3, 4)),
    np.array(5.0),
    np.zeros((0, 3)),
    np.arange(7, dtype=">i4"),
    np.array([b"ab", b"c"]),
    np.zeros(3, dtype=[("x", "f8"), ("y", "i4")]),
])
def test_round_trip_matches_numpy_and_is_writable(a):
    raw = _npy(a)
    ref = np.load(io.BytesIO(raw))
    for data in (raw, bytearray(raw)):
        r = decode_part("npy", data)
        assert r.dtype == ref.dtype and r.shape == ref.shape and np.array_equal(r, ref)
        assert r.flags.writeable and r.flags.f_contiguous == ref.flags.f_contiguous
        r[...] = r  # writable


def test_bytearray_buffer_is_used_in_place_and_bytes_are_copied():
    raw = _npy(np.arange(1000.0))
    buf = bytearray(raw)
    r = decode_part("npy", buf)
    assert np.shares_memory(r, np.frombuffer(buf, dtype=np.uint8))
    r2 = decode_part("npy", raw)
    assert not np.shares_memory(r2, np.frombuffer(raw, dtype=np.uint8))


def test_truncated_padded_object_and_garbage_parts_are_refused():
    raw = _npy(np.arange(100.0))
    with pytest.raises(FormatError, match="data bytes"):
        decode_part("npy", raw[:-8])
    with pytest.raises(FormatError, match="data bytes"):
        decode_part("npy", raw + b"\0" * 8)
    with pytest.raises(FormatError, match="object"):
        decode_part("npy", _npy(np.array([{"a": 1}], dtype=object)))
    with pytest.raises(FormatError):
        decode_part("npy", b"not an npy file at all")
    with pytest.raises(FormatError):
        decode_part("npy", raw[:20])
