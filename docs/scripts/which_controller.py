"""Run the shipped benchmark suites and write their leaderboards into docs/which-controller.md.

For each suite (paper-auv, bluerov2-heavy) the full study runs (every draw of the suite
file), its outputs go to results/benchmark-<suite>/, its leaderboard replaces the text
between ``<!-- leaderboard: SUITE -->`` and ``<!-- /leaderboard -->`` in the page, and
the box plots the page shows are copied to docs/images/benchmark-<suite>-boxplots-<scenario>.png.

Run: python docs/scripts/which_controller.py [SUITE ...]      (about 15 minutes on 2 cores)
     python docs/scripts/which_controller.py --from-results     (the page from the studies already run)
"""

import json
import math
import re
import shutil
import sys
from pathlib import Path

from auvtrack.io.files import write_text
from auvtrack.studies.benchmark import find_suite, leaderboard_markdown, run_benchmark

DOCS = Path(__file__).resolve().parents[1]
PAGE = DOCS / "which-controller.md"
SUITES = ["paper-auv", "bluerov2-heavy"]
#: the box plots the page shows
FIGURES = ("boxplots-paper-mission.png", "boxplots-survey.png")


def section(data: dict) -> str:
    """The leaderboard for the page: without its title, scenario headings one level down."""
    lines = leaderboard_markdown(data).splitlines()
    body = [line for line in lines if not line.startswith("# ")]
    text = "\n".join("#" + line if line.startswith("## ") else line for line in body).strip()
    return text + (f"\n\n{data['runs_done']} runs in {data['wall_seconds']:.0f} s on {data['engine']}, "
                   f"`auvtrack benchmark {data['suite']}`.")


def main(names: list[str], from_results: bool = False) -> None:
    page = PAGE.read_text(encoding="utf-8")
    for name in names:
        out = Path("results") / f"benchmark-{name}"
        if from_results:
            data = json.loads((out / "benchmark.json").read_text(encoding="utf-8"))
            for rows in data["summary"].values():      # JSON's null is a percentile on a failed run: +inf
                for row in rows:
                    for value in row.values():
                        if isinstance(value, dict):
                            value.update({k: math.inf if v is None else v for k, v in value.items()})
        else:
            data = run_benchmark(find_suite(name), out=out, progress=True)
        marker = re.compile(rf"(<!-- leaderboard: {re.escape(name)} -->).*?(<!-- /leaderboard -->)", re.S)
        if not marker.search(page):
            raise SystemExit(f"{PAGE} has no '<!-- leaderboard: {name} -->' ... '<!-- /leaderboard -->' block")
        text = section(data)
        page = marker.sub(lambda m, text=text: m.group(1) + "\n" + text + "\n" + m.group(2), page)
        for png in out.glob("boxplots-*.png"):
            if png.name in FIGURES:
                shutil.copyfile(png, DOCS / "images" / f"benchmark-{name}-{png.name}")
        print(f"{name}: {data['runs_done']} runs in {data['wall_seconds']:.0f} s")
    write_text(PAGE, page)


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--from-results"]
    main(args or SUITES, from_results="--from-results" in sys.argv[1:])
