#!/usr/bin/env python3
"""Lists the longest functions in C++ sources (lines from the signature's brace to its close).

Usage: scripts/function_sizes.py [--over N] [--top K] DIR_OR_FILE...
A function is a brace block opened at namespace or class scope whose header (the text since the
previous ';', '{' or '}') has a parameter list and is not a namespace, class, struct, enum or
initialiser. Lambdas and nested blocks count toward the function that holds them. Comments,
strings and character literals are skipped. Exits 1 when --over is given and some function is
longer than N lines.
"""
import argparse
import os
import re
import sys

CONTAINER = re.compile(r"^\s*(template\s*<.*>\s*)?(namespace|class|struct|union|enum|extern)\b")


def strip(src):
    """Source with comments, strings and char literals blanked (newlines kept)."""
    out, i, n = [], 0, len(src)
    while i < n:
        c = src[i]
        if src.startswith("//", i):
            j = src.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif src.startswith("/*", i):
            j = src.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join(ch if ch == "\n" else " " for ch in src[i:j]))
            i = j
        elif src.startswith('R"', i):
            m = re.match(r'R"([^(]*)\(', src[i:])
            end = src.find(")" + m.group(1) + '"', i) if m else -1
            j = n if end < 0 else end + len(m.group(1)) + 2
            out.append("".join(ch if ch == "\n" else " " for ch in src[i:j]))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and src[j] != c:
                j += 2 if src[j] == "\\" else 1
            out.append(c + " " * (j - i - 1) + c)
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def functions(path):
    text = strip(open(path, encoding="utf-8", errors="replace").read())
    stack = []  # per open brace: ("container"|"function"|"block", start line, name)
    header_start = 0
    line = 1
    for i, c in enumerate(text):
        if c == "\n":
            line += 1
        elif c == "{":
            header = text[header_start:i]
            inside_function = any(kind == "function" for kind, _, _ in stack)
            if inside_function:
                stack.append(("block", line, ""))
            elif CONTAINER.match(header.strip()) or "(" not in header or header.rstrip().endswith("="):
                stack.append(("container", line, ""))
            else:
                name = header.strip().split("(")[0].split()[-1] if header.strip().split("(")[0].split() else "?"
                first = line - header[len(header.rstrip()) - len(header.rstrip().lstrip()):].count("\n")
                stack.append(("function", line, name))
            header_start = i + 1
        elif c == "}":
            if stack:
                kind, start, name = stack.pop()
                if kind == "function":
                    yield name, start, line
            header_start = i + 1
        elif c == ";":
            header_start = i + 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--over", type=int, default=0)
    ap.add_argument("--top", type=int, default=15)
    a = ap.parse_args()
    rows = []
    for p in a.paths:
        files = [p] if os.path.isfile(p) else [os.path.join(d, f) for d, _, fs in os.walk(p) for f in fs]
        for f in sorted(files):
            if f.endswith((".cpp", ".h")):
                rows += [(end - start + 1, f, name, start) for name, start, end in functions(f)]
    rows.sort(reverse=True)
    for n, f, name, start in rows[: a.top]:
        print(f"{n:5d}  {f}:{start}  {name}")
    if a.over:
        over = [r for r in rows if r[0] > a.over]
        print(f"{len(over)} functions over {a.over} lines")
        sys.exit(1 if over else 0)


if __name__ == "__main__":
    main()
