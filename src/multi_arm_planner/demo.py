"""The harvesting demo (`make demo`, scripts/demo): the command line. A scenario file (demo_scenario), its run in
the simulated default cell (demo_run, through CellClient), what the cell reported (demo_recorder), the report
(demo_report) and the pictures (demo_render). The format and the report's fields are in docs/demo.md."""

import argparse
import json
import os
import signal
import sys
import time

from .demo_report import arm_distances, build_report, json_ready, report_markdown, summary_table
from .demo_run import CellError, run_scenario
from .demo_scenario import ScenarioError, load_scenario

OUTPUT_FILES = ("report.md", "report.json", "timeline.png", "cell.gif", "commander.log", "safety_monitor.log")


def main(argv=None):
    parser = argparse.ArgumentParser(description="The harvesting demo: the simulated two-arm cell picks the fruit of a "
                                                 "scenario (format: docs/demo.md) and reports on it.")
    parser.add_argument("--scenario", required=True, help="scenario YAML file")
    parser.add_argument("--output", required=True, help="directory for report.md, report.json and the pictures")
    parser.add_argument("--config", default=None,
                        help="cell configuration (default config/two_arms.yaml; e.g. config/two_arms_real.yaml for "
                             "the real-arm margins, with the simulated arms)")
    args = parser.parse_args(argv)
    # A TERM (e.g. from a test's timeout) unwinds like Ctrl-C, through PrivateRos' exit: the cell is stopped.
    signal.signal(signal.SIGTERM, signal.default_int_handler)

    from . import Cell
    from .demo_render import render_animation, render_timeline

    config = os.path.abspath(args.config) if args.config else None
    cell = Cell.load(config)
    try:
        scenario = load_scenario(args.scenario, cell)
    except ScenarioError as e:
        print(f"demo: {e}", file=sys.stderr)
        return 2
    output = os.path.abspath(args.output)
    os.makedirs(output, exist_ok=True)
    for name in OUTPUT_FILES:  # no picture of an earlier run may pass for this one's
        if os.path.exists(os.path.join(output, name)):
            os.remove(os.path.join(output, name))
    print(f"demo: scenario {scenario.name!r}: {len(scenario.fruit)} fruit, {len(scenario.canopy)} canopy objects, "
          f"planner {scenario.planner}", flush=True)
    started = time.time()
    try:
        record = run_scenario(scenario, cell, output, out=lambda line: print(line, flush=True), config=config)
    except CellError as e:
        print(f"demo: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("demo: interrupted; the cell is stopped", file=sys.stderr)
        return 130

    times, distances = arm_distances(cell, record["joint_states"])
    report = build_report(record, distances)
    with open(os.path.join(output, "report.json"), "w") as f:
        json.dump(json_ready(report), f, indent=2)
    with open(os.path.join(output, "report.md"), "w") as f:
        f.write(report_markdown(report))
    print("demo: rendering timeline.png and cell.gif ...", flush=True)
    render_timeline(record, times, distances, os.path.join(output, "timeline.png"))
    render_animation(cell, record, os.path.join(output, "cell.gif"))
    print(f"demo: done in {time.time() - started:.0f} s\n", flush=True)
    print(summary_table(report, output))
    return 0 if report["success"] else 1
