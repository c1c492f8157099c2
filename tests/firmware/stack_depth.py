#!/usr/bin/env python3
"""Worst-case stack depth of a function from `-Z emit-stack-sizes` objects.

usage: stack_depth.py [--size] ROOT OBJECT...

With --size: the code size instead, the sum of the `nm -S` sizes of every function reachable
from the root in the objects given (each counted once), by crate.

Reads each function's frame from the `.stack_sizes` section (`llvm-readobj --stack-sizes`)
and the calls between functions from the relocations of `call`/`jmp` instructions
(`objdump -dr`), then prints the deepest call chain from the first function whose demangled
name contains ROOT. Each call adds its return address (8 bytes on x86-64); a `jmp`
to a symbol is a tail call (the caller's frame is gone). Functions without a `.stack_sizes`
entry (memcpy, …) count 0 and are listed. Recursion is reported, not followed.
"""
import re
import subprocess
import sys


def frames(objs):
    out = subprocess.run(["llvm-readobj", "--stack-sizes", *objs], capture_output=True, text=True).stdout
    sizes = {}
    for m in re.finditer(r"Functions: \[([^\]]*)\]\s*Size: (0x[0-9A-Fa-f]+|\d+)", out):
        for f in m.group(1).split(","):
            sizes[f.strip()] = int(m.group(2), 0)
    return sizes


def calls(objs):
    graph, cur, last = {}, None, None
    for obj in objs:
        out = subprocess.run(["objdump", "-dr", "--no-show-raw-insn", obj], capture_output=True, text=True).stdout
        for line in out.splitlines():
            m = re.match(r"^[0-9a-f]+ <(.+)>:$", line)
            if m:
                cur = m.group(1)
                graph.setdefault(cur, set())
                continue
            m = re.search(r"\s(call|jmp)\w*\s", line)
            if m:
                last = m.group(1)
                continue
            # A function whose address is loaded from the GOT is called through a register.
            m = re.search(r"R_X86_64_(?:REX_)?GOTPCRELX?\s+([^\s+-]+)", line)
            if m and cur:
                graph[cur].add((m.group(1), False))
                continue
            m = re.search(r"R_X86_64_(?:PLT32|PC32)\s+([^\s+-]+)", line)
            if m and cur and last:
                graph[cur].add((m.group(1).removeprefix(".text."), last == "jmp"))
                last = None
            elif line.strip():
                last = None if not re.search(r"R_X86_64", line) else last
    return graph


def demangle(names):
    out = subprocess.run(["c++filt"], input="\n".join(names), capture_output=True, text=True).stdout
    clean = [re.sub(r"::h[0-9a-f]{16}$", "", re.sub(r"\[[0-9a-f]+\]", "", n)) for n in out.splitlines()]
    return dict(zip(names, clean))


def find_roots(root, names, graph, dm):
    """The functions named `root` exactly, else those whose name contains it."""
    exact = [n for n in names if dm.get(n, n) == root and n in graph]
    return exact or [n for n in names if root in dm.get(n, n) and n in graph]


def symbol_sizes(objs):
    sizes = {}
    for obj in objs:
        out = subprocess.run(["nm", "-S", obj], capture_output=True, text=True).stdout
        for line in out.splitlines():
            parts = line.split()
            if len(parts) == 4 and parts[2] in "tTwW":
                sizes[parts[3]] = int(parts[1], 16)
    return sizes


def code_size(root_sub, objs):
    graph, sizes = calls(objs), symbol_sizes(objs)
    names = sorted(set(sizes) | set(graph))
    dm = demangle(names)
    roots = find_roots(root_sub, names, graph, dm)
    if not roots:
        sys.exit(f"no function matching {root_sub!r}")
    seen, todo = set(), [roots[0]]
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        todo.extend(c for c, _ in graph.get(f, ()))
    by_crate, missing = {}, set()
    for f in seen:
        if f not in sizes:
            missing.add(dm.get(f, f))
            continue
        name = dm.get(f, f).lstrip("<")
        crate = re.split(r"::|\W", name, maxsplit=1)[0] or "?"
        by_crate[crate] = by_crate.get(crate, 0) + sizes[f]
    print(f"{dm.get(roots[0], roots[0])}: {sum(by_crate.values())} bytes of code reachable")
    for crate, n in sorted(by_crate.items(), key=lambda x: -x[1]):
        print(f"    {n:7d}  {crate}")
    if missing:
        print("outside the objects given (not counted):", ", ".join(sorted(missing))[:600])


def main():
    if sys.argv[1] == "--size":
        return code_size(sys.argv[2], sys.argv[3:])
    root_sub, objs = sys.argv[1], sys.argv[2:]
    sizes, graph = frames(objs), calls(objs)
    names = sorted(set(sizes) | set(graph) | {c for v in graph.values() for c, _ in v})
    dm = demangle(names)
    roots = find_roots(root_sub, names, graph, dm)
    if not roots:
        sys.exit(f"no function matching {root_sub!r}")
    memo, unknown, recursive = {}, set(), set()

    def depth(f, stack):
        if f in memo:
            return memo[f]
        if f in stack:
            recursive.add(dm.get(f, f))
            return 0, [f]
        if f not in sizes:
            unknown.add(dm.get(f, f))
        own = sizes.get(f, 0)
        best, chain = own, [f]
        for c, tail in graph.get(f, ()):
            d, ch = depth(c, stack | {f})
            total = d if tail else own + 8 + d
            if total > best:
                best, chain = total, [f] + ch
        memo[f] = (best, chain)
        return memo[f]

    for r in roots:
        d, chain = depth(r, frozenset())
        print(f"{dm.get(r, r)}: {d} bytes (frame {sizes.get(r, 0)})")
        for f in chain:
            print(f"    {sizes.get(f, 0):6d}  {dm.get(f, f)[:110]}")
    if unknown:
        print("no stack size (counted 0):", ", ".join(sorted(unknown))[:600])
    if recursive:
        print("recursive:", ", ".join(sorted(recursive)))


if __name__ == "__main__":
    main()
