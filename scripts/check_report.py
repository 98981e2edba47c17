#!/usr/bin/env python
"""Open a report written by ``amplify_wm.report.write_report`` in headless Chromium and check that
every image decoded and every video has a frame.

    .venv/bin/python scripts/check_report.py runs/main/report.html [--chromium PATH]

Prints the check as JSON. Exit code 0: all loaded; 1: something failed to load; 2: no browser
(install one: `apt-get install chromium`, or set $AMPLIFY_CHROMIUM).
"""

from __future__ import annotations

import argparse
import json
import sys

from amplify_wm.report import BrowserUnavailable, check_report_in_browser


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("html", help="the report.html to check")
    parser.add_argument("--chromium", default=None, help="browser binary (default: $AMPLIFY_CHROMIUM, then PATH)")
    parser.add_argument("--timeout", type=float, default=60, help="seconds the browser may take")
    args = parser.parse_args(argv)
    try:
        result = check_report_in_browser(args.html, chromium=args.chromium, timeout_s=args.timeout)
    except BrowserUnavailable as err:
        print(json.dumps({"error": str(err)}, indent=2))
        return 2
    print(json.dumps(result, indent=2))
    return 1 if result["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
