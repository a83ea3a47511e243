#!/usr/bin/env python3
"""Compare two evaluation folders report by report: every report.json under OLD against the one
at the same place under NEW, ignoring what may differ between runs of the same settings (the
command line, the times taken, fields a newer report adds). Prints one line per report and
exits non-zero when any figure differs.

Usage: scripts/compare-reports.py OLD NEW   (e.g. evaluation/ /tmp/eval-new)
"""
import json
import pathlib
import sys

IGNORED = {"command", "elapsed_s", "read_s", "report_command", "seconds"}


def strip(value):
    if isinstance(value, dict):
        return {k: strip(v) for k, v in value.items() if k not in IGNORED}
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def first_difference(old, new, path=""):
    """The first place where `old` differs from `new` (keys only in `new` are additions)."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in old:
            if k not in new:
                return f"{path}.{k} missing"
            d = first_difference(old[k], new[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return f"{path}: {len(old)} items, now {len(new)}"
        for i, (a, b) in enumerate(zip(old, new)):
            d = first_difference(a, b, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if old == new else f"{path}: {old!r} → {new!r}"


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    old_root, new_root = map(pathlib.Path, sys.argv[1:])
    differ = 0
    for old_path in sorted(old_root.rglob("report.json")):
        rel = old_path.relative_to(old_root)
        new_path = new_root / rel
        if not new_path.exists():
            print(f"missing    {rel.parent}")
            differ += 1
            continue
        old = strip(json.loads(old_path.read_text()))
        new = strip(json.loads(new_path.read_text()))
        d = first_difference(old, new)
        print(f"{'identical' if d is None else 'DIFFERENT'}  {rel.parent}" + (f"  ({d})" if d else ""))
        differ += d is not None
    sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
