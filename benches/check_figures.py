#!/usr/bin/env python3
"""Checks that the docs quote docs/FIGURES.md correctly.

Every citation "(docs/FIGURES.md, F7)" (or "(docs/FIGURES.md, F3, F4)") in README.md and docs/*.md
quotes the text just before it: back to the previous citation, a sentence end, a ';' or ':', a
table cell's '|', a list item's start or a blank line. Every number in that text must appear in
the cited row(s) of docs/FIGURES.md (any cell: figure, value or how it is measured), the text
must quote at least one number, and a marker such as ⟨F7⟩ (a value still to be filled in from
the table) counts as a mismatch unless --allow-markers. A quick run's table (FIGURES_QUICK=1) is
refused: it is no source for the docs.

    python3 benches/check_figures.py [--allow-markers] [--figures docs/FIGURES.md] [FILE.md …]

Prints each mismatch as FILE:LINE and exits 1 on any; stdlib only.
"""
import argparse
import glob
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CITE = re.compile(r"\(docs/FIGURES\.md,\s*(F\d+(?:\s*(?:,|and)\s*F\d+)*)\)")
MARKER = re.compile(r"⟨(F\d+)⟩")
SEP = "[ \u00a0\u2009\u202f]"  # thousands separators the docs use: space, no-break and thin spaces
NUMBER = re.compile(rf"(?<![\w.⟨])\d+(?:{SEP}\d{{3}}(?!\d))*(?:\.\d+)?(?:[eE][-+−]?\d+)?(?![\w⟩])")
# Where a quote starts, looking back from its citation.
BOUNDARIES = [re.compile(p) for p in (
    r"\n\s*\n",                 # a blank line
    r"\n[ \t]*(?:[-*+]|\d+\.)\s",  # a list item's start
    r"\|", r";", r":\s",         # a table cell, a clause
    r"[.!?](?:\s|$)",           # a sentence end
)]


def numbers(text):
    """The numbers in text, normalised ('1 024' -> 1024.0, '2e-19' -> 2e-19)."""
    out = []
    for m in NUMBER.finditer(text):
        s = re.sub(SEP, "", m.group(0)).replace("−", "-")
        try:
            out.append((m.group(0), float(s)))
        except ValueError:
            pass
    return out


def parse_figures(path):
    text = open(path, encoding="utf-8").read()
    rows = {}
    for line in text.splitlines():
        if not re.match(r"\|\s*F\d+\s*\|", line):
            continue
        cells = [c.replace("\\|", "|").strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
        if len(cells) < 3:
            continue
        rows[cells[0]] = cells[1:]
    return text, rows


def quote_before(text, end):
    """The text a citation ending at `end` quotes: from the last boundary before it."""
    start = 0
    for b in BOUNDARIES:
        for m in b.finditer(text, 0, end):
            start = max(start, m.end())
    return start


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--figures", default=os.path.join(ROOT, "docs", "FIGURES.md"))
    ap.add_argument("--allow-markers", action="store_true",
                    help="do not count ⟨Fn⟩ markers (values still to fill in) as mismatches")
    ap.add_argument("files", nargs="*", help="Markdown files (default: README.md and docs/*.md)")
    a = ap.parse_args()
    if not os.path.exists(a.figures):
        print(f"check_figures: {os.path.relpath(a.figures, ROOT)} is missing: run bash benches/figures.sh")
        return 1
    ftext, rows = parse_figures(a.figures)
    if "QUICK RUN" in ftext:
        print(f"check_figures: {os.path.relpath(a.figures, ROOT)} is a quick run (FIGURES_QUICK=1), "
              "no source for the docs: run bash benches/figures.sh")
        return 1
    files = a.files or [os.path.join(ROOT, "README.md")] + sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))
    files = [f for f in files if os.path.abspath(f) != os.path.abspath(a.figures)]
    bad = checked = 0
    for path in files:
        text = open(path, encoding="utf-8").read()
        rel = os.path.relpath(path, ROOT)
        prev_end = 0
        for m in CITE.finditer(text):
            checked += 1
            ids = re.findall(r"F\d+", m.group(1))
            start = max(prev_end, quote_before(text, m.start()))
            prev_end = m.end()
            quote = text[start:m.start()]
            where = f"{rel}:{text.count(chr(10), 0, m.start()) + 1}"
            shown = " ".join(quote.split())
            problems = []
            missing = [i for i in ids if i not in rows]
            if missing:
                problems.append(f"cites {', '.join(missing)}, which {os.path.relpath(a.figures, ROOT)} has no row for")
            held = set()
            for i in ids:
                for cell in rows.get(i, []):
                    held.update(v for _, v in numbers(cell))
            marks = MARKER.findall(quote)
            for mk in marks:
                if mk not in ids:
                    problems.append(f"holds marker ⟨{mk}⟩ but cites {', '.join(ids)}")
                elif not a.allow_markers:
                    problems.append(f"holds marker ⟨{mk}⟩: fill in the value from row {mk}")
            nums = numbers(MARKER.sub(" ", quote))
            if not nums and not marks:
                problems.append("quotes no number")
            if not missing:
                for raw, v in nums:
                    if v not in held:
                        problems.append(f"quotes {raw}, which row {', '.join(ids)} does not hold")
            if problems:
                bad += 1
                value = "; ".join(f"{i}: {rows[i][1]}" for i in ids if i in rows and len(rows[i]) > 1)
                print(f"{where}: «{shown}» (docs/FIGURES.md, {', '.join(ids)})")
                for p in problems:
                    print(f"    {p}")
                if value:
                    print(f"    row {value}")
    if bad:
        print(f"check_figures: {bad} of {checked} citations do not match docs/FIGURES.md")
        return 1
    print(f"check_figures: {checked} citations of docs/FIGURES.md, all match")
    return 0


if __name__ == "__main__":
    sys.exit(main())
