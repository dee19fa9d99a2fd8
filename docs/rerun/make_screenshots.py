"""Regenerate the README's Rerun screenshots from the commands printed beside them.

    python docs/rerun/make_screenshots.py [--work runs/screenshots] [--record-only] [--reuse] [--tool PATH]

Reads the README's "Recordings (Rerun)" section: each command in backticks
(``python -m ...``) is followed by the images it makes (``![...](docs/rerun/NAME.png)``).
Runs each command as printed, with only its output paths (``--rrd``, ``--rerun``,
``--out``) moved under ``--work`` (never into results/), then opens each recording
in the real viewer (``../shared/tools/rrd-screenshot``, a virtual display) and clicks
the tabs SHOTS names, finding each tab's place on the first screenshot (tab titles
are runs of bright pixels in the tab bar). Writes the PNGs to docs/rerun/ and
docs/rerun/screenshots.json: per image its command, the tabs clicked and what the
recording held (tab names, view names), which tests/test_screenshots.py checks
against the README and a fresh recording, without a display; an evolve command's
summary and champions are kept in docs/rerun/OUT-NAME/ (small JSON files) so the test
can rebuild its recording without evolving again.
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
SECTION = "## Recordings (Rerun)"
IMAGES = REPO / "docs" / "rerun"
FACTS = IMAGES / "screenshots.json"
TOOL = REPO.parent / "shared" / "tools" / "rrd-screenshot"
OUTPUT_OPTIONS = ("--rrd", "--rerun", "--out")
TOP_BAR = (44, 58)  # y band (px of the 1600x1000 screen) of the top-level tab titles
SUB_BAR = (71, 85)  # y band of the tab titles one level down (the time-series tabs)
SUB_X0 = 810  # the time-series tabs start right of this (the right half of a replay tab)

# image -> the click that shows it, made after the previous image's: None (as the file opens),
# ("top", i) for the i-th top-level tab, ("sub", i) for the i-th time-series tab (negative: from the end)
SHOTS: dict[str, tuple[str, int] | None] = {
    "review-replay.png": None,
    "review-whole-run.png": ("sub", 1),
    "review-difference.png": ("sub", 2),
    "review-network.png": ("top", 1),
    "evolve-seed-0.png": None,
    "evolve-seed-0-whole-run.png": ("sub", 1),
    "evolve-seed-1.png": ("top", 1),
    "evolve-seed-2.png": ("top", 2),
    "evolve-progress.png": ("top", -1),
}


def readme_plan(text: str) -> list[dict]:
    """[{"command": str, "images": [NAME.png, ...]}] from the README's Rerun section, in order."""
    start = text.index(SECTION)
    end = text.find("\n## ", start + len(SECTION))
    plan: list[dict] = []
    for line in text[start : end if end > 0 else None].splitlines():
        for cmd in re.findall(r"`(python -m [^`]+)`", line):
            plan.append({"command": cmd, "images": []})
        for img in re.findall(r"!\[[^\]]*\]\(docs/rerun/([^)]+\.png)\)", line):
            if not plan:
                raise ValueError(f"image {img} comes before any command in {SECTION!r}")
            plan[-1]["images"].append(img)
    return [p for p in plan if p["images"]]


def moved_command(command: str, work: Path) -> tuple[list[str], Path]:
    """The command's arguments with its output paths under ``work``, and the recording it writes."""
    args = shlex.split(command)
    rrd = None
    for i, a in enumerate(args[:-1]):
        if a in OUTPUT_OPTIONS:
            args[i + 1] = str(work / Path(args[i + 1]).name)
            if a != "--out":
                rrd = Path(args[i + 1])
    if rrd is None:
        raise ValueError(f"{command!r} writes no recording (--rrd or --rerun)")
    return args, rrd


def find_tabs(png: Path, band: tuple[int, int], x0: int = 0, gap: int = 14) -> list[tuple[int, int]]:
    """(start, end) x of each tab title in a band of a screenshot: runs of bright pixels, gaps over ``gap`` px apart."""
    import numpy as np
    from PIL import Image

    img = np.asarray(Image.open(png).convert("L")).astype(int)
    ink = (img[band[0] : band[1], x0:] > 90).any(axis=0)
    tabs: list[tuple[int, int]] = []
    start = last = None
    for x in np.flatnonzero(ink):
        if start is None or x - last > gap:
            if start is not None:
                tabs.append((start + x0, last + x0))
            start = x
        last = x
    if start is not None:
        tabs.append((start + x0, last + x0))
    return tabs


def keep_run(out: Path, dest: Path) -> None:
    """Copy an evolve --out folder's summary and champions to ``dest`` (the test rebuilds the recording from them)."""
    if dest.exists():
        shutil.rmtree(dest)
    (dest / "champions").mkdir(parents=True)
    shutil.copyfile(out / "summary.json", dest / "summary.json")
    for f in sorted((out / "champions").glob("*.json")):
        shutil.copyfile(f, dest / "champions" / f.name)


def recording_facts(rrd: Path) -> dict:
    """What a recording's layout holds: top-level tab names and, per tab, its view names."""
    if str(REPO) not in sys.path:  # the readers live with the tests (tests/rrd.py)
        sys.path.insert(0, str(REPO))
    from tests.rrd import blueprint_views, read_blueprint

    bp = read_blueprint(rrd)
    root = bp["root"]
    tops = root["children"] if root["kind"] == "tabs" else [root]
    views = blueprint_views(bp)
    return {
        "tabs": [t["name"] for t in tops],
        "views": {t["name"]: [v["name"] for v in views if t["name"] in v["tabs"]] for t in tops},
    }


def click_point(kind: str, index: int, top: list, sub: list) -> str:
    """The rrd-screenshot action clicking the middle of a tab title."""
    tabs = top if kind == "top" else sub
    a, b = tabs[index]
    return f"click:{(a + b) // 2},{(TOP_BAR if kind == 'top' else SUB_BAR)[0] + 7}"


def active_tab(png: Path, band: tuple[int, int], tabs: list[tuple[int, int]]) -> int | None:
    """Which tab of a bar is selected: the one title drawn in white (the others are grey, at most ~130 of 255)."""
    import numpy as np
    from PIL import Image

    img = np.asarray(Image.open(png).convert("L")).astype(int)[band[0] : band[1]]
    lit = [i for i, (a, b) in enumerate(tabs) if np.percentile(img[:, a : b + 1], 99) > 200]
    return lit[0] if len(lit) == 1 else None


def shoot(rrd: Path, images: list[str], work: Path, tool: Path, settle: int = 20, tries: int = 3) -> list[dict]:
    """Open a recording in the viewer, click through to each image, copy the PNGs into docs/rerun/.

    The first screenshot gives the tab positions; the clicks follow ``settle`` s after it
    (a loaded machine may still be drawing) and a click on the first tab (already open),
    and when a clicked tab is not the one
    selected on the screenshot after the click, all clicks are retried with a longer
    wait, up to ``tries`` times.
    """
    probe = work / f"{rrd.stem}-probe"
    run([str(tool), str(rrd), str(probe), "25"])
    first = Path(f"{probe}-1.png")
    top, sub = find_tabs(first, TOP_BAR), find_tabs(first, SUB_BAR, SUB_X0)
    actions, clicked = [], []
    for name in images[1:]:
        kind, index = SHOTS[name]
        actions.append(click_point(kind, index, top, sub))
        clicked.append((kind, index))
    shots = work / rrd.stem
    for attempt in range(tries):
        wait = settle * (attempt + 1)
        # a click on the open first tab first: on a loaded machine the first click after the wait was lost
        warm = click_point("top", 0, top, sub)
        run([str(tool), str(rrd), str(shots), "25", f"sleep:{wait}", warm, *actions])
        pngs = [Path(f"{shots}-{i}.png") for i in range(3, len(images) + 3)]  # -1: loaded, -2: waited, -3: warmed
        ok = all(
            active_tab(png, TOP_BAR if kind == "top" else SUB_BAR, top if kind == "top" else sub)
            == range(len(top if kind == "top" else sub))[index]
            for png, (kind, index) in zip(pngs[1:], clicked, strict=True)
        )
        if ok:
            break
        print(f"a click did not take (attempt {attempt + 1}); again with {settle * (attempt + 2)} s to settle")
    else:
        raise RuntimeError(f"{rrd}: the viewer did not answer every click after {tries} tries")
    out = []
    for i, name in enumerate(images):
        shutil.copyfile(pngs[i], IMAGES / name)
        out.append(
            {
                "image": name,
                "click": None if i == 0 else list(clicked[i - 1]),
                "action": None if i == 0 else actions[i - 1],
            }
        )
    return out


def make(cmd: list[str]) -> None:
    """Run a README command (output paths already moved) afresh: its own earlier outputs under --work go first."""
    for i, a in enumerate(cmd[:-1]):
        target = Path(cmd[i + 1])
        if a in OUTPUT_OPTIONS and target.exists():
            shutil.rmtree(target) if target.is_dir() else target.unlink()
    run([sys.executable if cmd[0] == "python" else cmd[0], *cmd[1:]])


def run(args: list[str]) -> None:
    """Run a command from the repository root under nice, failing loudly."""
    print("+", shlex.join(args), flush=True)
    subprocess.run(["nice", "-n", "10", *args], cwd=REPO, check=True)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(prog="python docs/rerun/make_screenshots.py", description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=REPO / "runs" / "screenshots", help="recordings and raw PNGs")
    ap.add_argument("--record-only", action="store_true", help="make the recordings and facts, take no screenshots")
    ap.add_argument("--tool", type=Path, default=TOOL, help="the rrd-screenshot script")
    ap.add_argument(
        "--reuse",
        action="store_true",
        help="keep a recording already made under --work by the same command (retake the screenshots only)",
    )
    args = ap.parse_args(argv)
    work = args.work.resolve()
    if work == REPO / "results" or REPO / "results" in work.parents:
        ap.error("--work must not be in results/")
    work.mkdir(parents=True, exist_ok=True)
    plan = readme_plan(README.read_text())
    unknown = [img for p in plan for img in p["images"] if img not in SHOTS]
    if unknown:
        ap.error(f"the README shows images this script does not know how to take: {unknown}")
    facts = []
    for p in plan:
        cmd, rrd = moved_command(p["command"], work)
        if SHOTS[p["images"][0]] is not None:
            ap.error(f"{p['images'][0]}: the first image of a command is the recording as it opens")
        if args.reuse and rrd.exists():
            print(f"reusing {rrd} (made by: {shlex.join(cmd)})")
        else:
            make(cmd)
        entry = {"command": p["command"], "recording": recording_facts(rrd), "images": p["images"]}
        if "--out" in cmd:  # an evolve run: keep what it found, small JSON files, for the test
            keep_run(Path(cmd[cmd.index("--out") + 1]), IMAGES / Path(cmd[cmd.index("--out") + 1]).name)
            entry["run"] = str((IMAGES / Path(cmd[cmd.index("--out") + 1]).name).relative_to(REPO))
        if not args.record_only:
            entry["shots"] = shoot(rrd, p["images"], work, args.tool)
        facts.append(entry)
    FACTS.write_text(json.dumps(facts, indent=1) + "\n")
    print(
        f"wrote {FACTS.relative_to(REPO)}"
        + (
            ""
            if args.record_only
            else f" and {sum(len(p['images']) for p in plan)} images in {IMAGES.relative_to(REPO)}"
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
