"""The rule base of the seed's Table 7-1 (weight adjustment from e and ė), loaded from YAML.

``configs/fnn/table_7_1.yaml`` holds the 7 x 7 matrix as data, with the design rationale in its
comments: the seed kept one cell in its text (e = BN, ė = BP -> M) and the other 48 are
designed.  :func:`load_rule_table` validates the file and returns a frozen :class:`RuleTable`
whose ``out_index[j, i]`` is the output term index for ė term ``j`` and e term ``i``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, field_validator, model_validator

from core.config import FieldError, FiniteFloat, line_of, read_yaml, validate
from core.errors import BadInput
from core.resources import config_path
from fnn.memberships import INPUT_TERMS, OUTPUT_TERMS

DEFAULT_TABLE = config_path("fnn", "table_7_1.yaml")


class RuleTableError(BadInput):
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


Universe = tuple[FiniteFloat, FiniteFloat]


class _SeedCell(BaseModel):
    model_config = ConfigDict(extra="forbid")

    e: str
    e_dot: str
    out: str


class RuleTableFile(BaseModel):
    """The schema of a rule-table file (``configs/fnn/table_7_1.yaml``)."""

    model_config = ConfigDict(extra="forbid")

    name: str | None = None
    inputs: tuple[Literal["e"], Literal["e_dot"]] = ("e", "e_dot")
    e_universe: Universe
    e_dot_universe: Universe
    output_universe: Universe
    terms_in: list[str] = list(INPUT_TERMS)
    terms_out: list[str] = list(OUTPUT_TERMS)
    rows: Literal["e_dot"] = "e_dot"
    columns: Literal["e"] = "e"
    table: dict[str, list[str]]
    seed_cells: list[_SeedCell] = []

    @field_validator("e_universe", "e_dot_universe", "output_universe")
    @classmethod
    def _ordered(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not v[1] > v[0]:
            raise ValueError(f"needs hi > lo, got {list(v)}")
        return v

    @model_validator(mode="after")
    def _complete(self) -> RuleTableFile:
        terms_in, terms_out = self.terms_in, self.terms_out
        if len(set(terms_in)) != len(terms_in):
            raise FieldError("terms_in", "term names must be unique")
        if len(set(terms_out)) != len(terms_out):
            raise FieldError("terms_out", "term names must be unique")
        missing = [t for t in terms_in if t not in self.table]
        if missing:
            raise FieldError("table", f"missing row {missing[0]!r}")
        extra = [t for t in self.table if t not in terms_in]
        if extra:
            raise FieldError(f"table.{extra[0]}", f"unknown row {extra[0]!r}")
        n = len(terms_in)
        for row_term in terms_in:
            row = self.table[row_term]
            if len(row) != n:
                raise FieldError(f"table.{row_term}", f"row {row_term!r} must list {n} "
                                 "output terms")
            for i, cell in enumerate(row):
                if cell not in terms_out:
                    raise FieldError(f"table.{row_term}[{i}]", f"column {terms_in[i]!r}: "
                                     f"unknown output term {cell!r}")
        return self


def rule_table_from_dict(data: dict, source: str = "<dict>", lines=None) -> RuleTable:
    """Validate a mapping (the YAML document) into a :class:`RuleTable`; errors
    (``RuleTableError``) name ``source:line: field: why``."""
    f = validate(RuleTableFile, data, source, lines, RuleTableError, "rule table")
    terms_in, terms_out = tuple(f.terms_in), tuple(f.terms_out)
    out = np.array([[terms_out.index(c) for c in f.table[t]] for t in terms_in],
                   dtype=np.int64)
    out.setflags(write=False)
    result = RuleTable(
        name=f.name if f.name is not None else Path(source).stem,
        terms_in=terms_in,
        terms_out=terms_out,
        e_universe=f.e_universe,
        e_dot_universe=f.e_dot_universe,
        output_universe=f.output_universe,
        out_index=out,
        seed_cells=tuple((c.e, c.e_dot, c.out) for c in f.seed_cells),
    )
    for k, (e_term, e_dot_term, want) in enumerate(result.seed_cells):
        try:
            got = result.lookup(e_term, e_dot_term)
        except RuleTableError as exc:
            raise RuleTableError.at(source, f"seed_cells[{k}]", str(exc),
                                    line_of(("seed_cells", k), lines or {})) from None
        if got != want:
            raise RuleTableError.at(source, f"seed_cells[{k}]",
                                    f"cell (e={e_term}, e_dot={e_dot_term}) is {got}, but the "
                                    f"seed says {want}", line_of(("seed_cells", k), lines or {}))
    return result




def load_rule_table(path: str | Path | None = None) -> RuleTable:
    """Load a rule table (default ``configs/fnn/table_7_1.yaml``)."""
    data, lines, source = read_yaml(path if path is not None else DEFAULT_TABLE,
                                    RuleTableError, "rule table")
    return rule_table_from_dict(data, source, lines)
