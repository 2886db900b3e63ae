"""The rule base of the seed's Table 7-1 (weight adjustment from e and ė), loaded from YAML.

``configs/fnn/table_7_1.yaml`` holds the 7 x 7 matrix as data, with the design rationale in its
comments: the seed kept one cell in its text (e = BN, ė = BP -> M) and the other 48 are
designed.  :func:`load_rule_table` validates the file and returns a frozen :class:`RuleTable`
whose ``out_index[j, i]`` is the output term index for ė term ``j`` and e term ``i``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.resources import config_path
from fnn.configfile import read_yaml
from fnn.memberships import INPUT_TERMS, OUTPUT_TERMS

DEFAULT_TABLE = config_path("fnn", "table_7_1.yaml")


class RuleTableError(ValueError):
    """A rule-table file is missing, malformed or contradicts the seed's kept cells."""


@dataclass(frozen=True)
class RuleTable:
    """A complete 2-input rule matrix: ``out_index[j_edot, i_e]`` indexes ``terms_out``."""

    name: str
    terms_in: tuple[str, ...]
    terms_out: tuple[str, ...]
    e_universe: tuple[float, float]
    e_dot_universe: tuple[float, float]
    output_universe: tuple[float, float]
    out_index: np.ndarray  # (n_in, n_in) int, rows e_dot, columns e; read-only
    seed_cells: tuple[tuple[str, str, str], ...] = ()

    def lookup(self, e_term: str, e_dot_term: str) -> str:
        """The output term of the rule ``if e is e_term and ė is e_dot_term``."""
        i = _term_index(self.terms_in, e_term, "e")
        j = _term_index(self.terms_in, e_dot_term, "e_dot")
        return self.terms_out[int(self.out_index[j, i])]

    def rules(self) -> list[tuple[str, str, str]]:
        """All rules as ``(e_term, e_dot_term, out_term)``, row by row."""
        return [
            (self.terms_in[i], self.terms_in[j], self.terms_out[int(self.out_index[j, i])])
            for j in range(len(self.terms_in))
            for i in range(len(self.terms_in))
        ]


def _term_index(terms: tuple[str, ...], term: str, what: str) -> int:
    try:
        return terms.index(term)
    except ValueError:
        raise RuleTableError(f"no {what} term {term!r} (terms: {', '.join(terms)})") from None


def _universe(data: dict, key: str, source: str) -> tuple[float, float]:
    value = data.get(key)
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise RuleTableError(f"{source}: {key} must be a list [lo, hi]")
    try:
        lo, hi = float(value[0]), float(value[1])
    except (TypeError, ValueError):
        raise RuleTableError(f"{source}: {key} must hold two numbers, got {value!r}") from None
    if not hi > lo:
        raise RuleTableError(f"{source}: {key} needs hi > lo, got {value!r}")
    return lo, hi


def rule_table_from_dict(data: dict, source: str = "<dict>") -> RuleTable:
    """Validate a mapping (the YAML document) into a :class:`RuleTable`; errors name the field."""
    if not isinstance(data, dict):
        raise RuleTableError(f"{source}: a rule table must be a mapping")
    terms_in = tuple(str(t) for t in data.get("terms_in", INPUT_TERMS))
    terms_out = tuple(str(t) for t in data.get("terms_out", OUTPUT_TERMS))
    if len(set(terms_in)) != len(terms_in) or len(set(terms_out)) != len(terms_out):
        raise RuleTableError(f"{source}: term names must be unique")
    if data.get("rows", "e_dot") != "e_dot" or data.get("columns", "e") != "e":
        raise RuleTableError(f"{source}: rows must be e_dot and columns e")
    table = data.get("table")
    if not isinstance(table, dict):
        raise RuleTableError(f"{source}: table must be a mapping of e_dot term -> row")
    missing = [t for t in terms_in if t not in table]
    extra = [str(t) for t in table if t not in terms_in]
    if missing or extra:
        what = f"missing row {missing[0]!r}" if missing else f"unknown row {extra[0]!r}"
        raise RuleTableError(f"{source}: table: {what}")
    n = len(terms_in)
    out = np.empty((n, n), dtype=np.int64)
    for j, row_term in enumerate(terms_in):
        row = table[row_term]
        if not isinstance(row, list) or len(row) != n:
            raise RuleTableError(f"{source}: table row {row_term!r} must list {n} output terms")
        for i, cell in enumerate(row):
            if str(cell) not in terms_out:
                raise RuleTableError(
                    f"{source}: table row {row_term!r}, column {terms_in[i]!r}: unknown output "
                    f"term {cell!r}"
                )
            out[j, i] = terms_out.index(str(cell))
    out.setflags(write=False)
    cells = []
    for k, cell in enumerate(data.get("seed_cells", []) or []):
        if not isinstance(cell, dict) or not {"e", "e_dot", "out"} <= set(cell):
            raise RuleTableError(f"{source}: seed_cells[{k}] needs e, e_dot and out")
        cells.append((str(cell["e"]), str(cell["e_dot"]), str(cell["out"])))
    result = RuleTable(
        name=str(data.get("name", Path(source).stem)),
        terms_in=terms_in,
        terms_out=terms_out,
        e_universe=_universe(data, "e_universe", source),
        e_dot_universe=_universe(data, "e_dot_universe", source),
        output_universe=_universe(data, "output_universe", source),
        out_index=out,
        seed_cells=tuple(cells),
    )
    for e_term, e_dot_term, want in result.seed_cells:
        got = result.lookup(e_term, e_dot_term)
        if got != want:
            raise RuleTableError(
                f"{source}: cell (e={e_term}, e_dot={e_dot_term}) is {got}, "
                f"but the seed says {want}"
            )
    return result


def load_rule_table(path: str | Path | None = None) -> RuleTable:
    """Load a rule table (default ``configs/fnn/table_7_1.yaml``)."""
    p = Path(path) if path is not None else DEFAULT_TABLE
    data = read_yaml(p, RuleTableError, "rule table")
    return rule_table_from_dict(data, source=str(p))
