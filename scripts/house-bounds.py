#!/usr/bin/env python3
"""The house's bounds (issue 24), printed by CI: goals to move toward, not gates.

- non-test files over 600 lines;
- functions over 80 lines outside `#[cfg(test)]` modules and `tests/`;
- import circles between the modules of one crate (`crate::a` used in `b` and
  `crate::b` in `a`, or a longer cycle);
- a command module (`launch/src/commands/<name>.rs` or `<name>/`) importing
  another command module: this one *is* a gate (exit 1), the rest only print.

Run from anywhere: `python3 scripts/house-bounds.py`.
"""

import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAX_FILE_LINES = 600
MAX_FN_LINES = 80
CRATES = ["common", "runtime", "master", "slave", "channel", "bridge", "launch", "record", "viz"]


def rust_files(crate):
    src = os.path.join(ROOT, crate, "src")
    for root, _, names in os.walk(src):
        for n in sorted(names):
            if n.endswith(".rs"):
                yield os.path.join(root, n)


def strip_tests(text):
    """The text before a trailing `#[cfg(test)] mod tests { ... }`."""
    m = re.search(r"^#\[cfg\(test\)\]\s*\n\s*mod \w+", text, re.M)
    return text[: m.start()] if m else text


def long_functions(path, text):
    """(name, first line, lines) of every `fn` longer than MAX_FN_LINES, by
    matching its braces (strings and comments are skipped coarsely)."""
    lines = strip_tests(text).split("\n")
    out = []
    fn_re = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?fn\s+(\w+)")
    i = 0
    while i < len(lines):
        m = fn_re.match(lines[i])
        if not m:
            i += 1
            continue
        name, start, depth, opened = m.group(6), i, 0, False
        j = i
        while j < len(lines):
            code = re.sub(r'"(\\.|[^"\\])*"', '""', lines[j].split("//")[0])
            code = re.sub(r"'(\\.|[^'\\])'", "''", code)
            if not opened and ";" in code and "{" not in code:
                break  # a declaration without a body
            depth += code.count("{") - code.count("}")
            opened = opened or "{" in code
            if opened and depth <= 0:
                break
            j += 1
        n = j - start + 1
        if opened and n > MAX_FN_LINES:
            out.append((name, start + 1, n))
        i = j + 1 if opened else i + 1
    return out


def module_of(crate, path):
    rel = os.path.relpath(path, os.path.join(ROOT, crate, "src"))
    parts = rel[:-3].split(os.sep)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return "::".join(parts) or "<root>"


def top(module):
    return module.split("::")[0]


def import_graph(crate):
    """Edges between a crate's top-level modules: `crate::x` named in a file of
    module `y` (x ≠ y), outside its tests."""
    edges = {}
    for path in rust_files(crate):
        text = strip_tests(open(path, encoding="utf-8").read())
        here = top(module_of(crate, path))
        used = set(re.findall(r"\bcrate::(\w+)", text))
        for block in re.findall(r"\bcrate::\{([^}]*)\}", text):
            used.update(re.findall(r"(?:^|,)\s*(\w+)", block))
        for u in used:
            if u != here and here != "<root>":
                edges.setdefault(here, set()).add(u)
    return edges


def cycles(edges):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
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
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def command_imports():
    """(command, the other command it imports) under launch/src/commands/."""
    base = os.path.join(ROOT, "launch", "src", "commands")
    if not os.path.isdir(base):
        return []
    names = {n[:-3] if n.endswith(".rs") else n for n in os.listdir(base) if n != "mod.rs"}
    bad = []
    for root, _, files in os.walk(base):
        for f in files:
            if not f.endswith(".rs") or (root == base and f == "mod.rs"):
                continue
            path = os.path.join(root, f)
            rel = os.path.relpath(path, base).split(os.sep)
            me = rel[0][:-3] if rel[0].endswith(".rs") else rel[0]
            text = open(path, encoding="utf-8").read()
            for other in set(re.findall(r"\bcrate::commands::(\w+)", text)) | (
                set(re.findall(r"\bsuper::(\w+)", text)) if len(rel) == 1 else set()
            ):
                if other in names and other != me:
                    bad.append((me, other))
    return sorted(set(bad))


def main():
    long_files, long_fns, circles = [], [], []
    for crate in CRATES:
        if not os.path.isdir(os.path.join(ROOT, crate, "src")):
            continue
        for path in rust_files(crate):
            text = open(path, encoding="utf-8").read()
            n = len(strip_tests(text).rstrip("\n").split("\n"))
            rel = os.path.relpath(path, ROOT)
            if n > MAX_FILE_LINES:
                long_files.append((n, rel))
            long_fns.extend((k, rel, line, name) for name, line, k in long_functions(path, text))
        circles.extend((crate, c) for c in cycles(import_graph(crate)))
    print(f"files over {MAX_FILE_LINES} lines (outside tests): {len(long_files)}")
    for n, rel in sorted(long_files, reverse=True):
        print(f"  {n:5}  {rel}")
    print(f"functions over {MAX_FN_LINES} lines (outside tests): {len(long_fns)}")
    for n, rel, line, name in sorted(long_fns, reverse=True):
        print(f"  {n:5}  {rel}:{line}  {name}")
    print(f"import circles between a crate's modules: {len(circles)}")
    for crate, c in circles:
        print(f"  {crate}: {' ↔ '.join(c)}")
    bad = command_imports()
    print(f"command modules importing another command: {len(bad)}")
    for me, other in bad:
        print(f"  commands::{me} imports commands::{other}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
