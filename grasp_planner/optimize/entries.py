"""Constraint entries collected per part and put into Clarabel's CSC form, with their slots.

A part (:class:`Entries`) is a set of entries at one place of their rows, written by one
array operation for many rows; :func:`finish` concatenates the parts, orders the entries by
(column, row) for CSC and lists the parameter entries and rhs terms in the rows' order
(by row, then place in the row), the order of the rows' terms as the rows are written.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: parameter kinds a coefficient can hold; "Aot" = Ā/θ, "Amot" = Ā m̄/θ (the majorisation's z)
KINDS = {"a": 0, "b": 1, "A": 2, "theta": 3, "finv": 4, "ybar": 5, "Aot": 6, "Amot": 7}
_PLACES = 8  # more than the terms of any row


class Entries:
    """Rows s = rhs − Σ coef x_col collected part by part, expanded into arrays at the end.

    A part is a set of entries at one place of their rows (rows (k,), columns (k,)) with a
    numeric value (scalar or (k,)), or a parameter coefficient: kind, pairs p (k,) and a
    coefficient (scalar or (k,)) — the entry is then coefficient × parameter[j, i], 0 until
    written. The grasp-matrix (tag 1) and joint-torque (tag 2) parts also keep ``src``,
    each entry's flat index into the dense matrix it comes from.
    """

    def __init__(self) -> None:
        self.terms: list[tuple] = []  # (rows, cols, place, value)
        self.params: list[tuple] = []  # (rows, cols, place, kind, pairs, coef)
        self.grasp: dict[int, tuple[int, np.ndarray]] = {}  # tag: (part number, src)
        self.rhs: list[tuple] = []  # (rows, place, kind, pairs, coef)
        self.const: list[tuple] = []  # (rows, values)
        self.n_rows = 0
        self.cones: list[tuple] = []

    def term(self, rows, cols, place: int, value) -> None:
        self.terms.append((rows, cols, place, value))

    def param(self, rows, cols, place: int, kind: str, pairs, coef) -> None:
        self.params.append((rows, cols, place, KINDS[kind], pairs, coef))

    def matrix(self, tag: int, rows, cols, values, src) -> None:
        self.grasp[tag] = (len(self.terms), src)
        # one place for the whole row: the stable sorts keep the entries in column order
        self.terms.append((rows, cols, 0, values))

    def b(self, rows, values) -> None:
        """Numeric rhs (each of these rows has no other number in its rhs)."""
        self.const.append((rows, values))

    def b_param(self, rows, place: int, kind: str, pairs, coef) -> None:
        self.rhs.append((rows, place, KINDS[kind], pairs, coef))

    def rows(self, k: int) -> int:
        """Reserve k rows; returns the first."""
        first, self.n_rows = self.n_rows, self.n_rows + k
        return first


def _spread(items, counts: list[int], dtype) -> np.ndarray:
    """Per-part scalars or (k,) arrays ``items`` as one array (the parts concatenated)."""
    if all(isinstance(x, np.ndarray) for x in items):
        return np.concatenate(items).astype(dtype, copy=False) if items else np.zeros(0, dtype)
    out = np.repeat(np.array([0 if isinstance(x, np.ndarray) else x for x in items],
                             dtype=dtype), counts)
    o = 0
    for x, k in zip(items, counts, strict=True):
        if isinstance(x, np.ndarray):
            out[o:o + k] = x
        o += k
    return out


@dataclass
class Built:
    """The rows as arrays: A in CSC (``data``, ``indices``, ``indptr``, ``shape``), ``b``,
    ``cones``; the parameter entries (positions in data, kind, j, i, coefficient) and rhs
    terms (row, kind, j, i, coefficient) in the rows' order; per tag (1: G, 2: joint
    torques) the grasp's entries (positions in data, src)."""

    data: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    shape: tuple[int, int]
    b: np.ndarray
    cones: list[tuple]
    entries: tuple[np.ndarray, ...]
    terms: tuple[np.ndarray, ...]
    grasp: dict[int, tuple[np.ndarray, np.ndarray]]


def finish(out: Entries, n_cols: int, n: int) -> Built:
    """The entries of ``out`` as a :class:`Built` program (x has ``n_cols`` columns;
    ``n`` contacts per scenario: pair p = j n + i)."""
    t_rows, t_cols, t_place, t_value = zip(*out.terms, strict=True)
    p_rows, p_cols, p_place, p_kind, p_pairs, p_coef = zip(*(out.params or [
        (np.zeros(0, dtype=int), np.zeros(0, dtype=int), 0, 0, np.zeros(0, dtype=int), 0.0)]),
        strict=True)
    tc, pc = [len(r) for r in t_rows], [len(r) for r in p_rows]
    n_terms = sum(tc)
    row = np.concatenate(t_rows + p_rows)
    col = np.concatenate(t_cols + p_cols)
    # an entry's place among its row's entries: row and place in one key
    in_row = row * _PLACES + np.repeat(np.array(t_place + p_place), tc + pc)
    value = _spread(t_value + (0.0,) * len(pc), tc + pc, float)  # (parameters: 0 until set)
    order = np.argsort(col * (out.n_rows * _PLACES) + in_row, kind="stable")  # CSC order
    pos = np.empty_like(order)
    pos[order] = np.arange(len(order))
    indptr = np.zeros(n_cols + 1, dtype=int)
    np.cumsum(np.bincount(col, minlength=n_cols), out=indptr[1:])
    b = np.zeros(out.n_rows)
    for rows, values in out.const:
        b[rows] = values
    # −0.0 → +0.0 (x + 0.0 does that): the rhs then matches a builder that sums its terms
    # onto 0.0, byte for byte
    b += 0.0
    # the parameter entries (after the numeric ones), and the rhs terms, in the rows' order
    o = np.argsort(in_row[n_terms:], kind="stable")
    j, i = np.divmod(np.concatenate(p_pairs)[o], n)
    entries = (pos[n_terms:][o], np.repeat(np.array(p_kind), pc)[o], j, i,
               _spread(p_coef, pc, float)[o])
    empty = (np.zeros(0, dtype=int), 0, 0, np.zeros(0, dtype=int), 0.0)
    r_rows, r_place, r_kind, r_pairs, r_coef = zip(*(out.rhs or [empty]), strict=True)
    rc = [len(r) for r in r_rows]
    r_row = np.concatenate(r_rows)
    o = np.argsort(r_row * _PLACES + np.repeat(np.array(r_place), rc), kind="stable")
    j, i = np.divmod(np.concatenate(r_pairs)[o], n)
    terms = (r_row[o], np.repeat(np.array(r_kind), rc)[o], j, i, _spread(r_coef, rc, float)[o])
    grasp = {}  # (each matrix was added in row-major order: already the rows' order)
    for tag, (part, src) in out.grasp.items():
        start = sum(tc[:part])
        grasp[tag] = (pos[start:start + tc[part]], src)
    return Built(value[order], row[order], indptr, (out.n_rows, n_cols), b, out.cones,
                 entries, terms, grasp)
