"""No import cycles among cobra_cli's modules, counting a package's __init__ as a module and imports inside
functions as imports. The layers and the per-package cycles are import-linter contracts (pyproject.toml,
`lint-imports` in make test); this also covers a package and its own modules, which those do not see."""

from __future__ import annotations

import grimp


def test_no_module_imports_itself_through_others():
    g = grimp.build_graph("cobra_cli", cache_dir=None)
    cycles = [
        " -> ".join((m, *g.find_shortest_chain(importer=d, imported=m)))
        for m in sorted(g.modules)
        for d in sorted(g.find_modules_directly_imported_by(m))
        if d != m and g.chain_exists(importer=d, imported=m)
    ]
    assert cycles == []
