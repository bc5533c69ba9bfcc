#!/usr/bin/env python3
"""Compares the machine code of the per-target functions (mpm::avx2::, mpm::avx512::) of two
builds of a program, function by function, after removing addresses: how many are the same
instruction for instruction, and the largest of those that differ (instructions before and
after). For a change that should not touch code generation (results/PORTABILITY.md).

    scripts/compare_codegen.py OLD_BINARY NEW_BINARY
"""
import collections
import re
import subprocess
import sys


def functions(path):
    """Demangled name -> its instructions with addresses and rip-relative offsets removed."""
    out = subprocess.run(["objdump", "-d", "--no-show-raw-insn", "-C", path], capture_output=True, text=True,
                         check=True).stdout
    funcs, name, body = {}, None, []
    for line in out.splitlines():
        m = re.match(r"^[0-9a-f]+ <(.*)>:$", line)
        if m:
            if name:
                funcs[name] = "\n".join(body)
            name, body = m.group(1), []
            continue
        if name and "\t" in line:
            ins = line.split("\t", 1)[1]
            ins = re.sub(r"[0-9a-f]{5,} <[^>]*>", "ADDR", ins)
            body.append(re.sub(r"-?0x[0-9a-f]+\(%rip\)", "RIP", ins).strip())
    if name:
        funcs[name] = "\n".join(body)
    return funcs


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    old, new = functions(sys.argv[1]), functions(sys.argv[2])
    stat, differ = collections.Counter(), []
    for name, body in old.items():
        m = re.search(r"mpm::(avx2|avx512)::", name)
        if not m:
            continue
        if name not in new:
            stat[f"{m.group(1)} only in the old build"] += 1
        elif body == new[name]:
            stat[f"{m.group(1)} identical"] += 1
        else:
            stat[f"{m.group(1)} differ"] += 1
            differ.append((body.count("\n") + 1, new[name].count("\n") + 1, name))
    print(dict(stat))
    for a, b, name in sorted(differ, reverse=True)[:40]:
        print(a, b, name[:160])


if __name__ == "__main__":
    main()
