#!/usr/bin/env python3
"""Runs every shipped study with one flgrip binary, or compares two such runs bit for bit.

  python3 scripts/compare-studies.py run  FLGRIP OUT    # runs studies/*.ini into OUT/
  python3 scripts/compare-studies.py diff OUT_A OUT_B [NAME...]  # exit 1 if any output differs
  python3 scripts/compare-studies.py run  FLGRIP OUT NAME...     # only these studies

Each study runs with the subcommand its kind names (paper* -> simulate and verify, identification*
-> identify, robustness* -> robustness, tuning* -> tune, gripper -> study), into OUT/results/NAME,
from a copy of studies/ in OUT/studies (robustness-identified reads ../results/identification).
`diff` compares every summary/estimates JSON and every CSV: JSON numbers exactly (as parsed, which
round-trips doubles), all fields except those that measure the run rather than the result
(TIMING_KEYS), CSV files byte for byte, and `verify`'s table with its timing column removed.
Refactorings that promise unchanged behaviour are checked with it (docs/architecture.md).
"""
import json
import os
import pathlib
import re
import shutil
import subprocess
import sys

TIMING_KEYS = {"time_s", "wall_time_s", "samples_per_s", "threads", "ranks", "study_file"}


def subcommands(name):
    if name == "gripper":
        return ["study"]
    for prefix, cmds in (("paper", ["simulate", "verify"]), ("identification", ["identify"]),
                         ("robustness", ["robustness"]), ("tuning", ["tune"])):
        if name.startswith(prefix):
            return cmds
    raise SystemExit(f"compare-studies: no subcommand known for studies/{name}.ini")


def run(flgrip, out, only=()):
    repo = pathlib.Path(__file__).resolve().parent.parent
    out = pathlib.Path(out).resolve()
    if out.exists():
        raise SystemExit(f"compare-studies: {out} exists; give a new folder")
    shutil.copytree(repo / "studies", out / "studies")
    (out / "results").mkdir()
    names = sorted(p.stem for p in (out / "studies").glob("*.ini") if not only or p.stem in only)
    # robustness-identified needs the identification's result.
    names.sort(key=lambda n: n == "robustness-identified")
    for name in names:
        for cmd in subcommands(name):
            args = [flgrip, cmd, str(out / "studies" / f"{name}.ini")]
            if cmd == "verify":
                log = out / "results" / f"{name}.verify.txt"
            else:
                args += ["--out", str(out / "results" / name)]
                log = out / "results" / f"{name}.{cmd}.log"
            with open(log, "w") as f:
                rc = subprocess.call(args, stdout=f, stderr=subprocess.STDOUT, cwd=out)
            print(f"{cmd:10s} {name:32s} exit {rc}", flush=True)
            (out / "results" / f"{name}.{cmd}.rc").write_text(f"{rc}\n")


def strip(o):
    if isinstance(o, dict):
        return {k: strip(v) for k, v in o.items() if k not in TIMING_KEYS}
    if isinstance(o, list):
        return [strip(v) for v in o]
    return o


def differences(a, b, path=""):
    """Every differing leaf, as "path: A != B" lines."""
    if type(a) is not type(b):
        yield f"{path}: {a!r} != {b!r}"
    elif isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                yield f"{path}.{k}: only in {'B' if k not in a else 'A'}"
            else:
                yield from differences(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list) and len(a) != len(b):
        yield f"{path}: length {len(a)} != {len(b)}"
    elif isinstance(a, list):
        for i, (x, y) in enumerate(zip(a, b)):
            yield from differences(x, y, f"{path}[{i}]")
    elif a != b:
        yield f"{path}: {a!r} != {b!r}"


def verify_table(text):
    # The timing column of `flgrip verify` ("... 12.3 ms") is the only run-dependent part.
    return re.sub(r"[0-9.]+ (ms|us|s)\b", "T", text)


def diff(a, b, only=()):
    a, b = pathlib.Path(a) / "results", pathlib.Path(b) / "results"
    files = sorted({p.relative_to(a) for p in a.rglob("*") if p.is_file()} |
                   {p.relative_to(b) for p in b.rglob("*") if p.is_file()})
    compared = differing = 0
    for rel in files:
        if only and rel.parts[0].split(".")[0] not in only:
            continue
        if rel.suffix not in (".json", ".csv", ".rc") and not rel.name.endswith(".verify.txt"):
            continue
        if rel.name.startswith(".flgrip"):
            continue
        compared += 1
        pa, pb = a / rel, b / rel
        if not pa.exists() or not pb.exists():
            print(f"{rel}: only in {'B' if not pa.exists() else 'A'}")
            differing += 1
            continue
        if rel.suffix == ".json":
            d = "\n  ".join(differences(strip(json.loads(pa.read_text())), strip(json.loads(pb.read_text()))))
        elif rel.name.endswith(".verify.txt"):
            d = None if verify_table(pa.read_text()) == verify_table(pb.read_text()) else "table differs"
        else:
            d = None if pa.read_bytes() == pb.read_bytes() else "bytes differ"
        if d:
            print(f"{rel}:\n  {d}")
            differing += 1
    print(f"compare-studies: {compared} files compared, {differing} differ")
    return 1 if differing else 0


if __name__ == "__main__":
    if len(sys.argv) < 4 or sys.argv[1] not in ("run", "diff"):
        raise SystemExit(__doc__)
    if sys.argv[1] == "run":
        run(os.path.abspath(sys.argv[2]), sys.argv[3], set(sys.argv[4:]))
    else:
        sys.exit(diff(sys.argv[2], sys.argv[3], set(sys.argv[4:])))
