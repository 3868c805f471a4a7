"""Code-size figures of the package: the longest functions (api/ and cli/ against 80
lines, everything against 120) and the line count of api/.

    python bench/code_figures.py [--top N]
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "uavmission"


def functions(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            out.append((node.end_lineno - node.lineno + 1, node.name))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=8)
    args = ap.parse_args()
    rows = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(ROOT)
        rows += [(n, f"{rel}:{name}") for n, name in functions(path)]
    rows.sort(reverse=True)
    ok = True
    for part, limit in (("uavmission/api/", 80), ("uavmission/cli/", 80), ("uavmission/", 120)):
        mine = [r for r in rows if r[1].startswith(part)]
        worst = mine[0] if mine else (0, "-")
        ok &= worst[0] <= limit
        print(f"longest function in {part:<16} {worst[0]:4d} lines (limit {limit}): {worst[1]}")
    print("longest functions:")
    for n, where in rows[: args.top]:
        print(f"  {n:4d}  {where}")
    api_lines = sum(len(p.read_text().splitlines()) for p in (PKG / "api").glob("*.py"))
    print(f"api/ lines: {api_lines}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
