"""Named layouts of the flat float vectors the compiled kernels read (no index list by hand).

A compiled kernel (:mod:`hsv_components.jit`) reads its constants from one float64 array,
``c[K_NAME]``: numba freezes module-level integers into the machine code, so an indexed read
costs what a named one would.  :class:`FieldLayout` turns *one* declaration, a tuple of
``(NAME, size)`` fields, into

* the index constants (:meth:`FieldLayout.indices`: ``{"K_NAME": offset}``, installed as module
  globals by the kernel's module);
* the packing of a ``{NAME: value or sequence}`` record into the vector (:meth:`pack`, which
  refuses a missing, unknown or wrongly sized field);
* the unpacking back into the record (:meth:`unpack`).

So a field added, removed or resized in the declaration moves every index with it.
"""
from __future__ import annotations

import math
from typing import Iterable, Mapping, Sequence


class FieldLayout:
    """Offsets of named fields (each of ``size`` floats, back to back) in one flat vector.

    Parameters
    ----------
    what : str
        What the vector is (for the error messages).
    fields : iterable of (str, int)
        ``(NAME, size)`` in vector order; names unique, sizes >= 1.
    """

    def __init__(self, what: str, fields: Iterable[tuple[str, int]]):
        self.what = what
        self.fields: tuple[tuple[str, int], ...] = tuple((str(n), int(k)) for n, k in fields)
        self.offsets: dict[str, int] = {}
        offset = 0
        for name, size in self.fields:
            if not name.isidentifier() or name in self.offsets:
                raise ValueError(f"{what} layout: field name {name!r} is not a new identifier")
            if size < 1:
                raise ValueError(f"{what} layout: field {name!r} has size {size} (at least 1)")
            self.offsets[name] = offset
            offset += size
        self.sizes: dict[str, int] = dict(self.fields)
        #: length of the vector
        self.size: int = offset

    def indices(self, prefix: str = "K_") -> dict[str, int]:
        """``{prefix + NAME: offset}`` for every field (the kernel's index constants).

        Parameters
        ----------
        prefix : str, optional
            Prefix of the names.

        Returns
        -------
        dict of str to int
            Name -> offset.
        """
        return {prefix + name: off for name, off in self.offsets.items()}

    def pack(self, record: Mapping[str, float | Sequence[float]]) -> list[float]:
        """The vector of ``record`` (every field exactly once; a size-1 field a float).

        Parameters
        ----------
        record : mapping
            Field name -> float (size 1) or sequence of floats.

        Returns
        -------
        list of float
            The vector, length :attr:`size`.

        Raises
        ------
        ValueError
            For a missing or unknown field, a sequence of the wrong length, or a NaN.
        """
        missing = [n for n in self.offsets if n not in record]
        unknown = [n for n in record if n not in self.offsets]
        if missing or unknown:
            raise ValueError(f"{self.what}: missing fields {missing}, unknown fields {unknown}")
        out = [0.0] * self.size
        for name, size in self.fields:
            value = record[name]
            values = [float(value)] if size == 1 else [float(v) for v in value]  # type: ignore[union-attr]
            if len(values) != size:
                raise ValueError(f"{self.what}: field {name} has {len(values)} values, expected {size}")
            if any(math.isnan(v) for v in values):
                raise ValueError(f"{self.what}: field {name} is NaN")
            off = self.offsets[name]
            out[off:off + size] = values
        return out

    def unpack(self, vector: Sequence[float]) -> dict[str, float | tuple[float, ...]]:
        """The record of a vector of this layout (inverse of :meth:`pack`).

        Parameters
        ----------
        vector : sequence of float
            A vector of length :attr:`size`.

        Returns
        -------
        dict
            Field name -> float (size 1) or tuple of floats.

        Raises
        ------
        ValueError
            For a vector of another length.
        """
        if len(vector) != self.size:
            raise ValueError(f"{self.what}: vector of {len(vector)} values, expected {self.size}")
        out: dict[str, float | tuple[float, ...]] = {}
        for name, size in self.fields:
            off = self.offsets[name]
            out[name] = float(vector[off]) if size == 1 else tuple(float(v) for v in vector[off:off + size])
        return out
