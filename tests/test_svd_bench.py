#!/usr/bin/env python3
"""svd_bench (bench/svd_bench.cpp): a short run checks and times every kernel this processor
runs and writes a CSV whose rows hold what the summary says; bad input is exit 2 with the
valid choices; the CSV is written whole or not at all.

    test_svd_bench.py --svd-bench PATH
"""
import argparse
import csv
import os
import subprocess
import sys
import tempfile


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--svd-bench", required=True)
    a = ap.parse_args()
    exe = a.svd_bench
    failures = []

    listed = subprocess.run([exe, "--list"], capture_output=True, text=True, check=True).stdout.split("\n")
    names = [line.split()[0] for line in listed if line.strip()]
    for must in ("svd3-f32", "rotation-newton-f64", "eigen-jacobisvd-f32"):
        if must not in names:
            failures.append(f"--list lacks {must}")

    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "svd.csv")
        for inp in ("elastic", "random", "step"):
            r = subprocess.run([exe, f"--input={inp}", "--matrices=128", "--rounds=5", "--sample-ms=1", f"--csv={out}"],
                               capture_output=True, text=True)
            if r.returncode != 0:
                failures.append(f"--input={inp}: exit {r.returncode}: {r.stderr[-500:]}")
                continue
            rows = list(csv.DictReader(open(out)))
            if sorted(r["kernel"] for r in rows) != sorted(names):
                failures.append(f"--input={inp}: the CSV's kernels are not --list's")
            for row in rows:
                tol = (1e-12 if row["type"] in ("f64", "d4", "d4x2") else 1e-5) * (1 if row["op"] in ("svd", "svd-warm") else 20)
                if row["judged"] == "yes" and not float(row["max_error"]) <= tol:
                    failures.append(f"{row['kernel']} on {inp}: max_error {row['max_error']} > {tol}")
                if not float(row["ns_per_matrix"]) > 0:
                    failures.append(f"{row['kernel']}: ns_per_matrix {row['ns_per_matrix']}")
                if row["type"] != "eigen-f32" and not float(row["flops_per_matrix"]) > 100:
                    failures.append(f"{row['kernel']}: flops_per_matrix {row['flops_per_matrix']}")
                if row["samples"] != "5":
                    failures.append(f"{row['kernel']}: samples {row['samples']}, expected 5")
            # Newton's rotation does less work than the SVD's on every input (its FLOPs
            # include the SVD for the inverted half of 'random').
            f = {row["kernel"]: float(row["flops_per_matrix"]) for row in rows}
            if not f["rotation-newton-f32"] < f["polar-svd-f32"]:
                failures.append(f"{inp}: rotation-newton FLOPs {f['rotation-newton-f32']} >= polar-svd's")
        # Bad input: exit 2, the valid choices named, no CSV left behind.
        out2 = os.path.join(d, "bad.csv")
        r = subprocess.run([exe, "--kernels=svd3-f32,nope", f"--csv={out2}"], capture_output=True, text=True)
        if r.returncode != 2 or "unknown kernel 'nope'" not in r.stderr or "svd3-f32" not in r.stderr:
            failures.append(f"unknown kernel: exit {r.returncode}, stderr {r.stderr!r}")
        if os.path.exists(out2) or os.path.exists(out2 + ".tmp"):
            failures.append("a failed run left a CSV behind")
        r = subprocess.run([exe, "--input=squashed"], capture_output=True, text=True)
        if r.returncode == 0 or "elastic" not in r.stderr:
            failures.append(f"--input=squashed: exit {r.returncode}, stderr {r.stderr!r}")

    for f in failures:
        print("FAIL:", f)
    print(f"svd_bench: {len(names)} kernels, {len(failures)} failures")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
