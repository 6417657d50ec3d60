#!/usr/bin/env python3
"""Import circles between a Rust crate's top-level modules.

    scripts/import-cycles.py crates/render/src [crates/cli/src ...]

A module's imports are the `crate::NAME` paths in its files (its own subfolder's files count as
the module; tests and comments are left out). Prints every circle (a strongly connected set of
more than one module) with the imports inside it, and exits 1 when there is one, 0 otherwise.
"""
import os
import re
import sys


def modules(root):
    """Top-level module name -> the text of its files (tests and comments removed)."""
    mods = {}
    for dirpath, _, files in os.walk(root):
        for f in files:
            if not f.endswith(".rs"):
                continue
            rel = os.path.relpath(os.path.join(dirpath, f), root)[:-3].split(os.sep)
            if rel in (["lib"], ["main"]):
                continue
            text = open(os.path.join(dirpath, f), encoding="utf-8").read()
            text = text.split("#[cfg(test)]\nmod tests")[0]
            text = re.sub(r"//.*", "", text)
            mods.setdefault(rel[0], []).append(text)
    return {m: "\n".join(t) for m, t in mods.items()}


def circles(mods):
    edges = {m: set() for m in mods}
    for m, text in mods.items():
        for target in re.findall(r"crate::(\w+)", text):
            if target in mods and target != m:
                edges[m].add(target)
    # Tarjan's strongly connected components.
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(mods):
        if v not in index:
            visit(v)
    return [(c, sorted((a, b) for a in c for b in edges[a] if b in c)) for c in out]


def main():
    found = False
    for root in sys.argv[1:]:
        for comp, inside in circles(modules(root)):
            found = True
            print(f"{root}: circle of {len(comp)}: {', '.join(comp)}")
            print("  " + ", ".join(f"{a} -> {b}" for a, b in inside))
    if not found:
        print("no import circles in " + ", ".join(sys.argv[1:]))
    sys.exit(1 if found else 0)


if __name__ == "__main__":
    main()
