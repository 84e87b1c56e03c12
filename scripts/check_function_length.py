#!/usr/bin/env python3
"""Fails when a function body outside tests/ is longer than the limit (default 120 lines).

usage: check_function_length.py ROOT [--limit N]

A function is a brace block opened by a line that reads as a signature (ends with ')', 'const',
'noexcept', 'override' or a trailing return type, then '{'), at file or class scope; comments,
string and character literals are blanked before braces are counted. Lambdas and local classes
count towards the function that holds them.
"""
import os
import re
import sys

SKIP = ("build", ".git", ".cache", "tests", "out")
SIG = re.compile(r"^\s{0,2}(\S.*\)\s*(const)?\s*(noexcept)?\s*(override)?\s*(->\s*[\w:<>, ]+)?\s*\{)\s*$")
NOT_FN = re.compile(r"^\s*(if|for|while|switch|else|do|namespace|struct|class|union|enum|return|case)\b")


def blank_literals(text):
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif text.startswith('R"', i):
            m = re.match(r'R"([^(]*)\(', text[i:])
            if not m:
                out.append(c)
                i += 1
                continue
            end = ")" + m.group(1) + '"'
            j = text.find(end, i + m.end())
            j = n if j < 0 else j + len(end)
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c == "'" and i > 0 and text[i - 1].isdigit():
            out.append(c)  # a digit separator (1'000'000), not a character literal
            i += 1
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            out.append(c + " " * (min(j, n) - i - 1) + (c if j < n else ""))
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def long_functions(root, limit):
    found = []
    for base, dirs, files in os.walk(root):
        rel = os.path.relpath(base, root)
        if rel.split(os.sep)[0] in SKIP:
            dirs[:] = []
            continue
        for f in sorted(files):
            if not f.endswith((".cpp", ".hpp", ".h", ".cc")):
                continue
            path = os.path.join(base, f)
            lines = blank_literals(open(path, errors="replace").read()).split("\n")
            i = 0
            while i < len(lines):
                line = lines[i]
                if SIG.match(line) and not NOT_FN.match(line) and "=" not in line.split("(")[0]:
                    depth, j = 0, i
                    while j < len(lines):
                        depth += lines[j].count("{") - lines[j].count("}")
                        if depth <= 0:
                            break
                        j += 1
                    if j - i + 1 > limit:
                        found.append((j - i + 1, os.path.relpath(path, root), i + 1, line.strip()[:70]))
                    i = j + 1
                    continue
                i += 1
    return found


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "."
    limit = int(sys.argv[sys.argv.index("--limit") + 1]) if "--limit" in sys.argv else 120
    found = long_functions(root, limit)
    for n, path, line, sig in sorted(found, reverse=True):
        print(f"{path}:{line}: {n} lines (limit {limit}): {sig}")
    if found:
        return 1
    print(f"function length: none over {limit} lines")
    return 0


if __name__ == "__main__":
    sys.exit(main())
