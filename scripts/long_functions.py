#!/usr/bin/env python3
"""Lists the functions longer than a limit and the files longer than a limit in Rust sources.

    python3 scripts/long_functions.py [--fn 120] [--file 600] DIR...

A function is counted from its `fn` line to the line of its closing brace; test modules
(`#[cfg(test)]` onwards, and files named tests.rs or *_tests.rs) are left out. Exits 1 when
anything is over, so a script can hold the limits.
"""
import argparse
import pathlib
import re
import sys

FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?fn\s+(\w+)")


def production_lines(text):
    lines = text.split("\n")
    for i, line in enumerate(lines):
        if line.strip() == "#[cfg(test)]" and i + 1 < len(lines) and "mod " in lines[i + 1]:
            return lines[:i]
    return lines


def functions(lines):
    i = 0
    while i < len(lines):
        m = FN.match(lines[i])
        if m and not lines[i].rstrip().endswith(";"):
            depth, started, j = 0, False, i
            while j < len(lines):
                code = re.sub(r'"(\\.|[^"\\])*"', '""', lines[j].split("//")[0])
                depth += code.count("{") - code.count("}")
                started = started or "{" in code
                if started and depth <= 0:
                    break
                j += 1
            yield m.group(6), i + 1, j - i + 1
        i += 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fn", type=int, default=120, dest="fn_limit")
    ap.add_argument("--file", type=int, default=600, dest="file_limit")
    ap.add_argument("dirs", nargs="+")
    args = ap.parse_args()
    over = 0
    for d in args.dirs:
        for path in sorted(pathlib.Path(d).rglob("*.rs")):
            if path.name == "tests.rs" or path.name.endswith("_tests.rs"):
                continue
            lines = production_lines(path.read_text())
            if len(lines) > args.file_limit:
                print(f"{path}: {len(lines)} lines")
                over += 1
            for name, line, length in functions(lines):
                if length > args.fn_limit:
                    print(f"{path}:{line}: fn {name} is {length} lines")
                    over += 1
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
