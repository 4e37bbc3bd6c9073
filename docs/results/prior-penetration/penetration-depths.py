"""Depth of the >5 mm penetrations in a prior_failures DUMP log (stderr), by what is entered.

Usage: python3 penetration-depths.py pf200-both.err
"""
import collections
import re
import sys

shelf = collections.defaultdict(list)
pair = []
for line in open(sys.argv[1]):
    m = re.match(r'PEN \S+ Some\("([a-z_]+?)_?\d*"\) pen ([\d.]+)', line)
    if m:
        shelf[m.group(1)].append(float(m.group(2)))
    m = re.match(r'OBJ \S+ Some\("\S+"\) pen ([\d.]+)', line)
    if m:
        pair.append(float(m.group(1)))


def quantiles(v):
    v = sorted(v)
    n = len(v)
    return f"n {n} p25 {v[n // 4]:.1f} p50 {v[n // 2]:.1f} p75 {v[3 * n // 4]:.1f} p90 {v[9 * n // 10]:.1f} mm; at most 10 mm {sum(x <= 10 for x in v) / n:.0%}"


for part in ("back", "side_left", "side_right", "board"):
    if shelf[part]:
        print(part, quantiles(shelf[part]))
print("object-object (each pair counted from both sides)", quantiles(pair))
