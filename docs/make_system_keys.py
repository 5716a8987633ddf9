"""Write docs/system_keys.md from the schema (mdwrinkle.config.schema), so that the page
lists every key with the default a system file gets, the accepted values and the meaning.

    .venv/bin/python docs/make_system_keys.py     # rewrites docs/system_keys.md

tests/test_docs.py checks that the page is what this script writes today.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from mdwrinkle.config.fields import accepted_words
from mdwrinkle.config.schema import SECTIONS, default_system, table_fields, table_of
from mdwrinkle.model.terms.registry import parameters_of, term_names

PAGE = Path(__file__).resolve().parent / "system_keys.md"

INTRO = """\
# System keys

<!-- written by docs/make_system_keys.py from mdwrinkle/config/schema.py; do not edit by hand -->

A system file is TOML with four tables, `[model]`, `[protocol]`, `[noise]` and `[events]`.
**One source of defaults:** a key a file leaves out takes the value of the packaged default
system (`mdwrinkle/systems/default.toml`, the *default* column below), so a file holding
only `[model] J = 0.05` is the default system with J = 0.05, and an empty file is the
default system. `mdwrinkle show FILE` prints the complete system a file resolves to, every
key commented; `--set TABLE.KEY=VALUE` changes one key on the command line
([commands.md](commands.md)). (The Python dataclasses `ModelParameters()` etc. keep their
own defaults, the literal Fig. 5 model, for code that builds them directly; a file never
gets those.)

Unknown keys, wrong types and out-of-range values stop the command before any work with a
one-line message naming the key and the accepted range (`model.N: got 3; accepted: an
integer >= 4`; exit code 2); so do a platform that does not exist (the message lists those
that do), a `delta` larger than `max_strain`, and a system estimated above the memory limit
(4 GiB; `MDWRINKLE_MAX_MEMORY_GIB` raises it). The dataclasses check the same when built in
Python. A system file is UTF-8, with or without a byte-order mark.

`[protocol]` holds the keys common to every protocol and those of each protocol (their
meaning starts with the protocol's name: `finite_rate:`, `quasistatic:`, `paper_cg:`); the
keys of a protocol that does not run are validated and kept, never read. What the protocols
do: [protocols.md](protocols.md). Words: [glossary.md](glossary.md). Units are the paper's
dimensionless ones.
"""


def cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def row(key: str, default, spec: dataclasses.Field) -> str:
    meta = spec.metadata
    return (f"| `{key}` | `{cell(repr(default))}` | {cell(accepted_words(meta))} | "
            f"{cell(meta['doc'])} |")


def page() -> str:
    """The text of docs/system_keys.md."""
    defaults = default_system()
    lines = [INTRO]
    for section in SECTIONS:
        table = getattr(defaults, section)
        values = table_of(table)
        lines += [f"## [{section}]", "", "| key | default | accepted | meaning |",
                  "| --- | --- | --- | --- |"]
        lines += [row(f"{section}.{name}", values.get(name), spec)
                  for name, spec in table_fields(table).items()]
        lines.append("")
        if section == "model":
            lines += ["## [model.extra.NAME]: terms added to Eq. (sim)", "",
                      "Each sub-table switches one term on (absent: off); its keys take these "
                      "defaults ([engine.md](engine.md)).", "",
                      "| key | default | accepted | meaning |", "| --- | --- | --- | --- |"]
            for term in term_names():
                for spec in dataclasses.fields(parameters_of(term)):
                    if "doc" in spec.metadata:
                        lines.append(row(f"model.extra.{term}.{spec.name}", spec.default, spec))
            lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    PAGE.write_text(page())
    print(f"wrote {PAGE}")
