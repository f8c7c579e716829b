#!/usr/bin/env python3
"""Reads every junit XML file under a directory and prints the failures, then 'N passed, N failed' last.

Exits 1 when a test failed or errored, or when no test ran at all (a silently skipped suite is a failure)."""
import pathlib
import sys
import xml.etree.ElementTree as ET


def main(root):
    passed, failed, failures = 0, 0, []
    files = sorted(pathlib.Path(root).rglob("*.xml"))
    for path in files:
        try:
            tree = ET.parse(path)
        except ET.ParseError as e:
            failed += 1
            failures.append(f"{path.name}: unreadable result file ({e})")
            continue
        for case in tree.iter("testcase"):
            bad = case.find("failure") if case.find("failure") is not None else case.find("error")
            if bad is not None:
                failed += 1
                failures.append(f"{path.name}: {case.get('classname', '')}.{case.get('name', '')}: "
                                f"{(bad.get('message') or bad.text or '').strip()[:300]}")
            elif case.find("skipped") is None:
                passed += 1
    for line in failures:
        print("FAILED", line)
    print(f"{passed} passed, {failed} failed")
    return 1 if failed or passed == 0 else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else ".ws/build/test_results"))
