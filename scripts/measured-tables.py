#!/usr/bin/env python3
"""Regenerates the book's tables of measured figures in place, with the date they were measured.

    scripts/measured-tables.py scale       # docs/benchmarks.md: `cargo bench --bench scale` (release)
    scripts/measured-tables.py breakdown   # docs/links.md: the breakdown points, from four `auvtb sweep`s

Each table sits between `<!-- begin generated: NAME … -->` and `<!-- end generated: NAME -->`; the script
replaces what is between them with "Measured DATE …" and the new table, so the diff shows what moved.
Options: --auvtb PATH (default: the release `auvtb` of $CARGO_TARGET_DIR, built if missing), --seeds A..B
(breakdown; default 1..6, the published five seeds), --out DIR (the sweeps' folders, default
results/breakdown), --print (print the table, leave the docs alone). Standard library only.
"""

import argparse
import csv
import datetime
import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
EXPERIMENT = "configs/experiments/links-single-leader.toml"
SCHEMES = ["lqr-distributed", "mpc-semi", "mpc-decentralized", "game-semi", "game-decentralized",
           "mpc-centralized", "game-centralized", "game-cooperative"]
CENTRALIZED = {"mpc-centralized", "game-centralized", "game-cooperative"}
LOSSES = ["0", "0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "0.7", "0.8", "0.9"]
PERIODS = ["0.2", "0.4", "1", "2", "4", "8"]
PROFILES = ["evologics-s2c-im", "whoi-umodem-fsk", "wl-m64"]
KEPT_M = 0.3


def replace_region(doc: Path, name: str, body: str) -> None:
    text = doc.read_text()
    pattern = re.compile(rf"(<!-- begin generated: {name}\b[^>]*-->\n).*?(<!-- end generated: {name} -->)", re.S)
    if not pattern.search(text):
        sys.exit(f"measured-tables: {doc} has no region '{name}' (<!-- begin generated: {name} … -->)")
    doc.write_text(pattern.sub(lambda m: m.group(1) + body + m.group(2), text, count=1))


def auvtb_path(arg: str | None) -> str:
    if arg:
        return arg
    target = Path(os.environ.get("CARGO_TARGET_DIR", Path.home() / ".cache/auv-testbed/target"))
    exe = target / "release" / "auvtb"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "--locked", "--bin", "auvtb"], cwd=REPO, check=True)
    return str(exe)


def sweep(auvtb: str, out: Path, seeds: str, sets: list[str]) -> list[dict]:
    cmd = [auvtb, "sweep", "--config", EXPERIMENT, "--schemes", ",".join(SCHEMES), "--seeds", seeds, "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    print("measured-tables:", " ".join(cmd), file=sys.stderr)
    subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    with open(REPO / out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def worst(rows: list[dict]) -> float:
    """The largest final error of a set of runs; a run that did not complete counts as infinite."""
    return max((float(r["final_error"]) if r["status"] == "completed" else float("inf")) for r in rows)


def by_value(rows: list[dict], scheme: str, key: str, values: list[str]) -> list[tuple[str, float]]:
    out = []
    for v in values:
        sel = [r for r in rows if r["scheme"] == scheme and float(r[key]) == float(v)]
        if not sel:
            sys.exit(f"measured-tables: no runs of {scheme} at {key} = {v}")
        out.append((v, worst(sel)))
    return out


def summarize(points: list[tuple[str, float]], unit) -> str:
    """"90 %" (kept up to the sweep's last value), "60 %" (and lost above), "10 %, and again from 30 %
    (0.39 m at 20 %)", "from 20 % on (0.43 m at 0 %)", or "nowhere"."""
    kept = [e <= KEPT_M for _, e in points]
    first_miss = next((i for i, k in enumerate(kept) if not k), None)
    if first_miss is None:
        return unit(points[-1][0], everywhere=True)
    miss = f"{points[first_miss][1]:.2f} m at {unit(points[first_miss][0])}"
    again = next((i for i in range(first_miss, len(points)) if all(kept[i:])), None)
    if first_miss == 0:
        return f"from {unit(points[again][0])} on ({miss})" if again is not None else f"nowhere ({miss})"
    text = unit(points[first_miss - 1][0])
    if again is not None:
        text += f", and again from {unit(points[again][0])}"
    return f"{text} ({miss})"


def percent(v: str, everywhere: bool = False) -> str:
    return f"{round(float(v) * 100)} %"


def seconds(v: str, everywhere: bool = False) -> str:
    return f"≥ {float(v):g} s" if everywhere else f"{float(v):g} s"


def breakdown(args) -> str:
    auvtb, out, seeds = auvtb_path(args.auvtb), Path(args.out), args.seeds
    losses = ",".join(LOSSES)
    ideal = sweep(auvtb, out / "loss-ideal", seeds,
                  ["links.profile=ideal", "links.share_period=0.2", f"profile.loss.bernoulli={losses}"])
    evo = sweep(auvtb, out / "loss-evologics", seeds, [f"profile.loss.bernoulli={losses}"])
    period = sweep(auvtb, out / "period", seeds, ["links.profile=ideal", f"links.share_period={','.join(PERIODS)}"])
    prof = sweep(auvtb, out / "profile", seeds, [f"links.profile={','.join(PROFILES)}"])
    lines = [
        "| scheme | Bernoulli loss, ideal timing | Bernoulli loss on EvoLogics (in place of its 2 %), 4 s shares "
        "| share period, ideal links | EvoLogics / WHOI / M64 at their documented periods |",
        "|---|---|---|---|---|",
    ]
    for s in SCHEMES:
        a = summarize(by_value(ideal, s, "profile.loss.bernoulli", LOSSES), percent)
        b = summarize(by_value(evo, s, "profile.loss.bernoulli", LOSSES), percent)
        c = "—" if s in CENTRALIZED else summarize(by_value(period, s, "links.share_period", PERIODS), seconds)
        d = " / ".join(
            "kept" if (e := worst([r for r in prof if r["scheme"] == s and r["links.profile"] == p])) <= KEPT_M
            else f"{e:.2f} m"
            for p in PROFILES)
        lines.append(f"| {s} | {a} | {b} | {c} | {d} |")
    n = len(range(*map(int, seeds.split("..")))) if ".." in seeds else seeds
    head = (f"Measured {datetime.date.today().isoformat()} (release build, {n} seeds, `--seeds {seeds}`); "
            "regenerate with `scripts/measured-tables.py breakdown`.\n\n")
    return head + "\n".join(lines) + "\n"


def scale(args) -> str:
    run = subprocess.run(["cargo", "bench", "--locked", "--bench", "scale"], cwd=REPO, check=True,
                         capture_output=True, text=True)
    table = [l for l in run.stdout.splitlines() if l.startswith("|")]
    if len(table) < 3:
        sys.exit(f"measured-tables: `cargo bench --bench scale` printed no table:\n{run.stdout}")
    head = (f"Measured {datetime.date.today().isoformat()} (medians of {os.environ.get('SCALE_REPS', '3')}); "
            "regenerate with `scripts/measured-tables.py scale` (runs `cargo bench --bench scale`).\n\n")
    return head + "\n".join(table) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("table", choices=["scale", "breakdown"])
    p.add_argument("--auvtb")
    p.add_argument("--seeds", default="1..6")
    p.add_argument("--out", default="results/breakdown")
    p.add_argument("--print", action="store_true", dest="print_only")
    args = p.parse_args()
    body = breakdown(args) if args.table == "breakdown" else scale(args)
    if args.print_only:
        print(body, end="")
    else:
        doc = REPO / "docs" / ("links.md" if args.table == "breakdown" else "benchmarks.md")
        replace_region(doc, args.table, body)
        print(f"measured-tables: {doc.relative_to(REPO)} updated", file=sys.stderr)


if __name__ == "__main__":
    main()
