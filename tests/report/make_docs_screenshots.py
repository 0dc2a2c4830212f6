"""Make docs/report-summary.png and docs/report-failing-case.png from a report folder, and
docs/report-likely-mistake.png from a graded submission's.

    conformance run --backend gl --backend reference --shaders shaders/template --out /tmp/docs_run
    python tests/report/make_docs_screenshots.py /tmp/docs_run/index.html docs --case 05_sphere_phong
    conformance grade shaders/mistakes/no-ndl-guard --out /tmp/docs_grade
    python tests/report/make_docs_screenshots.py /tmp/docs_grade/no-ndl-guard/index.html docs \
        --case 09_light_behind_grazing_even --case-file report-likely-mistake.png --summary-file ""

Needs Chromium (see report_browser.find_chromium).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report_browser import Chromium, find_chromium

from conformance.report.html import slug


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("index", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--case", default="05_sphere_phong", help="the failing case to show")
    p.add_argument("--case-file", default="report-failing-case.png", help="its screenshot's name in OUT")
    p.add_argument("--summary-file", default="report-summary.png", help='the summary\'s name in OUT ("": none)')
    p.add_argument("--width", type=int, default=1440)
    p.add_argument("--summary-height", type=int, default=1000)
    args = p.parse_args(argv)
    exe = find_chromium()
    if exe is None:
        print("no Chromium found", file=sys.stderr)
        return 2
    b = Chromium(exe)
    try:
        b.open(args.index.resolve().as_uri(), width=args.width, height=args.summary_height)
        b.evaluate("document.fonts.ready.then(() => true)")
        args.out.mkdir(parents=True, exist_ok=True)
        summary = b.screenshot(args.out / args.summary_file) if args.summary_file else None
        if not b.evaluate(f"document.querySelector('#case-{slug(args.case)}') !== null"):
            print(f"no case {args.case} in {args.index} (give --case the name of a case on that page)", file=sys.stderr)
            return 2
        # the case's heading, parameters and its first (failing) result
        box = b.evaluate(f"""(() => {{ const s = document.querySelector('#case-{slug(args.case)}');
            const a = s.querySelector('article'); const r = s.getBoundingClientRect(), e = a.getBoundingClientRect();
            return {{x: r.left + scrollX, y: r.top + scrollY, width: r.width, height: e.bottom - r.top + 8, scale: 1}}; }})()""")
        case = b.screenshot(args.out / args.case_file, clip=box)
        problems = b.console_messages() + b.dialogs()
    finally:
        b.close()
    print(*(path for path in (summary, case) if path), sep="\n")
    if problems:
        print("console:", *problems, sep="\n  ", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
