"""Write ``docs/options.md``: every selector's and every embedding's options, from their tables.

The page is generated, never edited by hand: ``python tools/options_doc.py`` rewrites it, and
``tests/test_options.py`` fails when it and the tables disagree.
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "docs" / "options.md"

HEAD = """# Options of the selectors and the embeddings

Generated from the tables the selectors and embeddings declare (`Selector.options`,
`Embedding.options`: `keyposes.options.Option` rows) by `tools/options_doc.py`; do not edit by
hand. `keyposes extract --help` shows the options that have a flag; every option can be given
in `Settings.selector_options` / `Settings.embedding_options` (or a TOML file's tables). Each
value is checked against its row by `keyposes.options.check` when the `Settings` are made; the
rules that tie two options together are the owner's `check`.
"""


def page() -> str:
    """The text of ``docs/options.md``."""
    from keyposes.embedding import EMBEDDINGS
    from keyposes.options import markdown
    from keyposes.selection import SELECTORS

    return (
        "\n".join(
            [
                HEAD,
                markdown({m: e.options for m, e in SELECTORS.items()}, title="Selectors"),
                markdown({n: e.options for n, e in EMBEDDINGS.items()}, title="Embeddings"),
            ]
        ).rstrip()
        + "\n"
    )


def main() -> int:
    PAGE.write_text(page())
    print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
